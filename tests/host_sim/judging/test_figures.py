"""The figures read back from their Axes: distinct band colours, whole-run count axes, and
the loiter centre drawn over every stretch outside DIG."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.colors import to_rgb  # noqa: E402
import pytest  # noqa: E402

from arva_es.codegen.layout import INPUT_DTYPE, MODE_DIG, MODE_SEEK, OUTPUT_DTYPE, STATUS_MODE_SHIFT  # noqa: E402
from arva_es.host_sim.judging import figures  # noqa: E402
from arva_es.host_sim.loops.closed_loop import SimResult  # noqa: E402

#: Phases of the synthetic flight: SEEK, a DIG that is cancelled, SEEK again (seconds).
DIG_FROM_S, DIG_TO_S, END_S = 40.0, 60.0, 120.0


@pytest.fixture(scope="module")
def seek_dig_seek(paper_design):
    """A recorded flight (no controller flown) that orbits p*, digs, and seeks again."""
    d = paper_design
    dt = 0.04                          # 25 Hz: the figure draws every sample
    t = np.arange(0.0, END_S, dt)
    geo = d.geometry
    w = 2 * np.pi / d.es.period_s
    plane = np.zeros((len(t), 3))
    plane[:, :2] = np.asarray(geo.p_star_plane) + 3.0 * np.stack([np.cos(w * t), np.sin(w * t)], axis=1)
    pos = geo.plane_to_ned(plane[:, :2])
    state = np.zeros((len(t), 12))
    state[:, :3] = pos
    inputs = np.zeros(len(t), INPUT_DTYPE)
    inputs["arva_new"][::10] = 1
    inputs["field_strength"] = 1.0
    outputs = np.zeros(len(t), OUTPUT_DTYPE)
    outputs["ref_ned_m"] = pos
    outputs["ref_plane_m"] = plane[:, :2]
    mode = np.where((t >= DIG_FROM_S) & (t < DIG_TO_S), MODE_DIG, MODE_SEEK)
    outputs["status"] = mode.astype(np.uint32) << STATUS_MODE_SHIFT
    result = SimResult(design=d, controller="mil", seed=1, dt=dt, time_s=t, true_state=state,
                       inputs=inputs, outputs=outputs, wall_s=1.0)
    fig = figures.paper_figure(result, "seek, dig, seek")
    yield fig
    plt.close(fig)


def _panel(fig, letter: str):
    return next(a for a in fig.axes if a.get_title().startswith(f"({letter})"))


def _rgb(artist):
    """Face colour of a patch (one RGBA) or of a collection (rows of RGBA), without alpha."""
    face = np.atleast_2d(artist.get_facecolor())
    return to_rgb(tuple(face[0]))


def test_dig_shading_and_box_bands_have_distinct_labelled_colours(seek_dig_seek):
    names = ("5x5 m box", "1x1 m box", "DIG phase")
    for letter in "cf":
        ax = _panel(seek_dig_seek, letter)
        handles, labels = ax.get_legend_handles_labels()
        assert set(names) <= set(labels)
        legend = {name: _rgb(handles[labels.index(name)]) for name in names}
        assert len(set(legend.values())) == 3, legend
        # what is drawn, not only the legend: the two bands and the DIG shading
        drawn = {a.get_label(): _rgb(a) for a in [*ax.patches, *ax.collections] if a.get_label() in names}
        assert drawn == legend
        green = to_rgb("C2")
        assert green not in drawn.values()


def test_loiter_centre_covers_the_seek_after_a_dig(seek_dig_seek, paper_design):
    ax = _panel(seek_dig_seek, "c")
    line = next(ln for ln in ax.get_lines() if ln.get_label() == "loiter centre")
    tc = np.asarray(line.get_xdata(), dtype=float)
    drawn = tc[np.isfinite(tc)]
    period = paper_design.es.period_s
    assert drawn.max() == pytest.approx(END_S - 0.04, abs=0.1)       # to the end, after the DIG
    assert np.any((drawn > DIG_TO_S) & (drawn < END_S))
    assert not np.any((drawn >= DIG_FROM_S) & (drawn < DIG_TO_S + period - 0.1))  # nothing over the DIG
    assert np.isnan(tc).sum() == 1                                              # one break: two stretches
    # the plane view (g) draws the same stretches
    g = _panel(seek_dig_seek, "g")
    centre = next(ln for ln in g.get_lines() if ln.get_label().startswith("loiter centre"))
    assert np.isfinite(np.asarray(centre.get_xdata(), dtype=float)).sum() == len(drawn)


def test_es_loiter_centre_breaks_at_dig():
    t = np.arange(0.0, 10.0, 0.5)
    xy = np.stack([t, -t], axis=1)
    mode = np.full(len(t), MODE_SEEK)
    mode[6:10] = MODE_DIG
    tc, centre = figures.es_loiter_centre(t, xy, mode, 1.0)
    assert np.isnan(tc).sum() == 1 and np.isnan(centre).all(axis=1).sum() == 1
    assert tc[0] == 0.5 and tc[-1] == t[-1]
    assert not np.any((tc >= t[6]) & (tc < t[10] + 0.5))
    np.testing.assert_allclose(centre[-1], xy[-2:].mean(axis=0))


def _records(n: int) -> dict:
    rng = np.random.default_rng(3)
    return {i: {"run": i, "outcome": "success",
                "metrics": {"t_box5_s": float(rng.uniform(50, 60)), "t_box1_s": float(rng.uniform(80, 90)),
                            "final_centre_error_m": float(rng.uniform(0, 0.3))},
                "mission_outcome": "found", "scenario": {"victim_plane_m": [0.0, 0.0, float(rng.uniform(1, 2))]},
                "mission": {"dig_point_error_m": float(rng.uniform(0.01, 0.4))}}
            for i in range(n)}


@pytest.mark.parametrize("n", [3, 7])
def test_histogram_count_axes_show_whole_runs(n):
    from arva_es.host_sim.campaigns.report import dig_errors_figure, histograms_figure
    for fig, count_axes in ((histograms_figure(_records(n)), slice(None)),
                            (dig_errors_figure(_records(n)), slice(0, 1))):
        try:
            for ax in fig.axes[count_axes]:         # the locator's ticks within the autoscaled limits
                lo, hi = ax.get_ylim()
                ticks = [v for v in ax.get_yticks() if lo <= v <= hi]
                assert len(ticks) >= 2 and all(float(v).is_integer() for v in ticks), ticks
        finally:
            plt.close(fig)
