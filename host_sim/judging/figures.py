"""The paper's nine-panel result figure (Fig. "Results of the SITL simulation") from a run.

Columns as in the paper: (a) 3-D trajectory over the search plane with iso-power lines,
(b)/(e)/(h) reference versus actual x, y, z, (c)/(f) optimum seeking in x_p and y_p with the
1x1 m and 5x5 m bands around p*, (d) the x_i y_i view, (g) the search-plane view with the
loiter centre, p* and the victim's projection, (i) the conditioned ARVA signal.  The mission
is drawn over it: the strip search (and its area) and the DIG phase in their own colours in
(g), the phases as bands on the time axes of (c) and (f), the dig point of the localisation.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from arva_es.files import atomic_file  # noqa: E402

from .metrics import loiter_centre  # noqa: E402
from arva_es.codegen.layout import MODE_DIG, MODE_STRIP, status_mode  # noqa: E402

_PLOT_HZ = 25.0

# Colour-blind-safe colours (Okabe and Ito), one per thing shaded: the box bands are blues
# of two shades, the phases their own hues, so no band and no phase share a colour.
#: Band of the 5x5 m box around p* on the (c)/(f) time axes.
BOX5_COLOUR = "#56B4E9"
#: Band of the 1x1 m box around p*.
BOX1_COLOUR = "#0072B2"
#: Mission phases shaded on the time axes and drawn on the plane view.
PHASE_COLOURS = {MODE_STRIP: "#CC79A7", MODE_DIG: "#E69F00"}


def _plane_grid(geo, xy_all: np.ndarray, n: int = 120):
    lo = np.minimum(xy_all.min(axis=0), geo.p_star_plane) - 8.0
    hi = np.maximum(xy_all.max(axis=0), geo.p_star_plane) + 8.0
    gx, gy = np.meshgrid(np.linspace(lo[0], hi[0], n), np.linspace(lo[1], hi[1], n))
    y = geo.conditioned_on_plane(np.stack([gx, gy], axis=-1))
    return gx, gy, y


def es_loiter_centre(time_s, plane, mode, period_s) -> tuple[np.ndarray, np.ndarray]:
    """The loiter centre of every stretch outside DIG (SEEK resumes after a DIG is cancelled),
    one NaN row between stretches so a line breaks there.

    Returns
    -------
    t_centre : (m,) array
    centre : (m, 2) array
    """
    outside = np.asarray(mode) != MODE_DIG
    edges = np.flatnonzero(np.diff(np.concatenate([[False], outside, [False]]).astype(np.int8)))
    ts, cs = [], []
    for start, stop in zip(edges[::2], edges[1::2]):
        tc, centre = loiter_centre(time_s[start:stop], plane[start:stop], period_s)
        if len(tc):
            if ts:
                ts.append(np.array([np.nan]))
                cs.append(np.full((1, 2), np.nan))
            ts.append(tc)
            cs.append(centre)
    if not ts:
        return np.empty(0), np.empty((0, 2))
    return np.concatenate(ts), np.vstack(cs)


def _draw_dig_point(g, a3d, geo, track) -> None:
    """The localisation's last estimate: dig point, 95 % confidence circle, fitted transmitter."""
    if track is None or not len(track.estimates):
        return
    e = track.estimates[-1]
    dig = e["dig_plane_m"].astype(float)
    g.plot(*dig, "P", color="C2", ms=10, label=f"dig point (fit), {float(e['depth_m']):.1f} m deep")
    r = float(e["radius_m"])
    if r < 1e3:
        ph = np.linspace(0, 2 * np.pi, 100)
        g.plot(dig[0] + r * np.cos(ph), dig[1] + r * np.sin(ph), color="C2", lw=1.0,
               label=f"95 % confidence, r = {r:.2f} m")
    t = e["transmitter_ned_m"].astype(float)
    a3d.scatter(t[0], t[1], -t[2], color="C2", marker="P", s=50, label="fitted transmitter")


def save_paper_figure(result, path, title: str = "") -> Path:
    """Draw the nine panels of ``result`` (a SimResult) into a PNG at ``path`` (atomic write).

    Returns
    -------
    pathlib.Path
        The written file.
    """
    fig = paper_figure(result, title)
    path = Path(path)
    try:
        with atomic_file(path) as tmp:
            fig.savefig(tmp, dpi=90)
    finally:
        plt.close(fig)
    return path


def paper_figure(result, title: str = ""):
    """The nine-panel figure of ``result`` (a matplotlib Figure; the caller closes it); each
    panel's title starts with its letter, "(a)" .. "(i)"."""
    d = result.design
    geo = d.geometry
    step = max(1, int(round(1.0 / (_PLOT_HZ * result.dt))))
    t = result.time_s[::step]
    pos = result.pos_ned[::step]
    ref = result.ref_ned[::step]
    plane = geo.ned_to_plane(pos)[:, :2]
    ref_plane = result.ref_plane[::step]
    mode = status_mode(result.outputs["status"][::step])
    tc, centre = es_loiter_centre(t, plane, mode, d.es.period_s)
    p_star, proj = np.asarray(geo.p_star_plane), np.asarray(geo.victim_projection_plane)
    gx, gy, ymap = _plane_grid(geo, np.vstack([plane, p_star[None], proj[None]]))
    levels = np.quantile(ymap, np.linspace(0.02, 0.9, 12))

    fig = plt.figure(figsize=(17, 13), constrained_layout=True)
    gs = fig.add_gridspec(3, 3)
    ax = {c: None for c in "abcdefghi"}
    ax["a"] = fig.add_subplot(gs[0, 0], projection="3d")
    for key, (r, c) in zip("dgbehcfi", [(0, 1), (0, 2), (1, 0), (1, 1), (1, 2), (2, 0), (2, 1), (2, 2)]):
        ax[key] = fig.add_subplot(gs[r, c])

    # (a) 3-D view, NED drawn with "up" = -z so the slope looks like a slope.
    a = ax["a"]
    grid_ned = geo.plane_to_ned(np.stack([gx, gy], axis=-1))
    cs = plt.figure().add_subplot().contour(gx, gy, ymap, levels=levels)   # iso-lines in plane coords
    plt.close(cs.axes.figure)
    for seg_level in cs.allsegs:
        for seg in seg_level:
            if len(seg) > 1:
                q = geo.plane_to_ned(seg)
                a.plot(q[:, 0], q[:, 1], -q[:, 2], color="0.6", lw=0.6)
    a.plot(pos[:, 0], pos[:, 1], -pos[:, 2], color="C0", lw=0.8, label="drone")
    ps = geo.plane_to_ned(p_star)
    a.scatter(*ps[:2], -ps[2], color="C3", marker="*", s=80, label="p*")
    v = geo.victim_ned
    a.scatter(v[0], v[1], -v[2], color="k", marker="x", s=50, label="victim")
    a.plot_surface(grid_ned[..., 0], grid_ned[..., 1], -grid_ned[..., 2], alpha=0.08, color="C2")
    a.set_xlabel("x_i north (m)")
    a.set_ylabel("y_i east (m)")
    a.set_zlabel("-z_i up (m)")
    a.set_title("(a) drone trajectory, 3-D view")
    a.legend(loc="upper left", fontsize=8)

    # (d) x_i y_i view
    b = ax["d"]
    b.plot(pos[:, 1], pos[:, 0], color="C0", lw=0.6, label="drone")
    b.plot(ps[1], ps[0], "*", color="C3", ms=12, label="p*")
    b.plot(v[1], v[0], "x", color="k", ms=9, label="victim")
    b.plot(pos[0, 1], pos[0, 0], "o", color="C2", label="start")
    b.set_xlabel("y_i east (m)")
    b.set_ylabel("x_i north (m)")
    b.set_aspect("equal", adjustable="datalim")
    b.set_title("(d) drone trajectory, x_i y_i view")
    b.legend(fontsize=8)

    # (g) plane view with iso-lines and the loiter centre
    g = ax["g"]
    g.contour(gx, gy, ymap, levels=levels, colors="0.7", linewidths=0.6)
    g.plot(plane[:, 0], plane[:, 1], color="C0", lw=0.4, alpha=0.7, label="drone")
    for m_, label in ((MODE_STRIP, "strip search"), (MODE_DIG, "DIG: to the dig point")):
        colour = PHASE_COLOURS[m_]
        sel = mode == m_
        if sel.any():
            g.plot(np.where(sel, plane[:, 0], np.nan), np.where(sel, plane[:, 1], np.nan), color=colour,
                   lw=1.2, label=label)
    if np.any(mode == MODE_STRIP):
        mis = d.config.mission
        (x0, y0), (x1, y1) = mis.area_min_m, mis.area_max_m
        g.plot([x0, x1, x1, x0, x0], [y0, y0, y1, y1, y0], color=PHASE_COLOURS[MODE_STRIP], lw=0.8, ls=":",
               label="area of interest")
    if len(centre):
        g.plot(centre[:, 0], centre[:, 1], color="k", lw=1.5, label="loiter centre (1 ES period)")
    g.plot(*p_star, "*", color="C3", ms=12, label="p* (optimum on the plane)")
    g.plot(*proj, "x", color="k", ms=9, label="victim projection")
    _draw_dig_point(g, ax["a"], geo, result.extra.get("locate"))
    g.set_xlabel("x_p (m)")
    g.set_ylabel("y_p (m)")
    g.set_aspect("equal", adjustable="datalim")
    g.set_title("(g) search-plane view, iso-lines of y = |h|^(-1/3)")
    g.legend(fontsize=8, loc="best")

    # (b, e, h) reference tracking in NED
    for key, i, name in (("b", 0, "x_i"), ("e", 1, "y_i"), ("h", 2, "z_i")):
        p_ = ax[key]
        p_.plot(t, ref[:, i], color="C1", lw=0.8, label="reference")
        p_.plot(t, pos[:, i], color="C0", lw=0.6, ls="--", label="actual")
        p_.set_xlabel("time (s)")
        p_.set_ylabel(f"{name} (m)")
        p_.set_title(f"({key}) reference tracking: {name}")
        p_.legend(fontsize=8)
        p_.grid(alpha=0.3)

    # (c, f) optimum seeking on the plane with the 1x1 and 5x5 m bands
    for key, i, name in (("c", 0, "x_p"), ("f", 1, "y_p")):
        p_ = ax[key]
        p_.axhspan(p_star[i] - 2.5, p_star[i] + 2.5, color=BOX5_COLOUR, alpha=0.18, label="5x5 m box")
        p_.axhspan(p_star[i] - 0.5, p_star[i] + 0.5, color=BOX1_COLOUR, alpha=0.35, label="1x1 m box")
        p_.plot(t, plane[:, i], color="C0", lw=0.5, label="drone")
        p_.plot(t, ref_plane[:, i], color="C1", lw=0.4, alpha=0.6, label="ES reference")
        if len(centre):
            p_.plot(tc, centre[:, i], color="k", lw=1.4, label="loiter centre")
        p_.axhline(p_star[i], color="C3", lw=0.8, label="p*")
        for m_, label in ((MODE_STRIP, "STRIP phase"), (MODE_DIG, "DIG phase")):
            sel = mode == m_
            if sel.any():
                p_.fill_between(t, 0, 1, where=sel, color=PHASE_COLOURS[m_], alpha=0.2, transform=p_.get_xaxis_transform(),
                                label=label)
        p_.set_xlabel("time (s)")
        p_.set_ylabel(f"{name} (m)")
        p_.set_title(f"({key}) optimum seeking: {name}")
        p_.legend(fontsize=7, ncol=2)
        p_.grid(alpha=0.3)

    # (i) conditioned ARVA signal
    i_ = ax["i"]
    ta, ya = result.arva_time_s, result.arva_y
    i_.plot(ta, ya, ".", ms=2.5, color="C0", label="y = |h_m|^(-1/3), samples")
    y_star = float(geo.conditioned_on_plane(p_star))
    i_.axhline(y_star, color="C3", lw=0.8, label=f"noise-free minimum at p* ({y_star:.2f})")
    i_.set_xlabel("time (s)")
    i_.set_ylabel("y (unit-dipole field units^(-1/3))")
    i_.set_title("(i) conditioned ARVA signal")
    i_.legend(fontsize=8)
    i_.grid(alpha=0.3)

    if title:
        fig.suptitle(title)
    return fig
