"""Localisation on a flown search: the samples of the SIL closed loop, the dig-point metrics in
`arva-es sim --json`, and the figure."""

import json

import pytest

from arva_es import cli


@pytest.mark.slow
def test_sim_json_reports_the_dig_point(tmp_path, capsys, default_design):
    """Paper scenario with the recommended configuration (sim's default), 150 s: the dig point
    is found (within 0.5 m, and stays) and is much closer to the victim's projection than p*
    (3.62 m off); the localisation's work step ran at its configured rate all along."""
    assert cli.main(["sim", "--duration", "150", "--json", "--out", str(tmp_path)]) == 0
    m = json.loads(capsys.readouterr().out)
    assert m["dig_estimates"] > 0 and m["locate_calls"] == 150 * default_design.config.locate.work_hz
    assert m["dig_point_error_m"] <= 0.25 < m["p_star_to_projection_m"]
    assert m["t_dig_s"] is not None and m["t_dig_s"] <= 150
    assert m["t_dig_after_first_sample_s"] <= m["t_dig_s"]
    assert abs(m["depth_error_m"]) <= 0.5
    assert m["dig_point_error_m"] <= m["final_radius_m"]
    assert (tmp_path / "paper_figure.png").stat().st_size > 50_000


def test_metrics_without_estimates(paper_design):
    from arva_es.host_sim.loops.locate_run import LocateTrack, locate_metrics
    import numpy as np
    from arva_es.codegen.locate import ESTIMATE_DTYPE
    m = locate_metrics(paper_design, LocateTrack(np.zeros(0), np.zeros(0, ESTIMATE_DTYPE), 10, None))
    assert m["dig_point_error_m"] is None and m["t_dig_s"] is None and m["dig_estimates"] == 0


def test_the_unknown_radius_is_reported_in_words_not_as_1e30_m():
    import numpy as np

    from arva_es.codegen.locate import LM
    from arva_es.host_sim.loops.locate_run import describe_radius

    sentinel = float(np.float32(LM["RADIUS_UNKNOWN"][0]))    # what the unit publishes
    assert describe_radius(sentinel).startswith("unknown")
    assert describe_radius(float("inf")).startswith("unknown")
    assert describe_radius(float("nan")).startswith("unknown")
    assert describe_radius(None) == "undefined"
    assert describe_radius(0.2921) == "0.29 m"
