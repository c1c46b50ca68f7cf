"""The pulse-separation study: its scenes keep to the standard and in range, its counts add up."""

import numpy as np

from arva_es.host_sim.studies.pulse_separation import DRONE_NED, random_scene, scene_outcome, study


def test_random_scenes_are_in_range_and_in_the_standard(paper_design):
    from arva_es.host_sim.plant.receiver import detection_field
    rng = np.random.default_rng(3)
    threshold = detection_field(paper_design.config.sim.arva_range_m)
    for count in (2, 3, 4):
        scene = random_scene(rng, count)
        assert len(scene) == count
        for tx in scene:
            assert 0.07 <= tx.pulse_s <= 0.15 and 0.7 <= tx.period_s <= 1.3
            assert np.linalg.norm(tx.field(DRONE_NED)) >= threshold


def test_counts_add_up_and_one_transmitter_alone_would_be_tracked(paper_design):
    rng = np.random.default_rng(4)
    row = scene_outcome(paper_design, random_scene(rng, 3), 15.0, seed=1)
    assert row["attributed"] <= row["clean"] <= row["bursts"] and row["overlaps"] == row["bursts"] - row["clean"]
    assert row["tracked"] == len(row["first_s"]) == len(row["identifiers"]) <= 3
    assert row["merges"] == 0
    alone = scene_outcome(paper_design, random_scene(rng, 1), 6.0, seed=1)
    assert alone["tracked"] == 1 and alone["overlaps"] == 0 and alone["attributed"] == alone["clean"] - 2
    out = study(paper_design, scenes=1, duration_s=8.0, seed=0)
    assert sorted(out) == [2, 3, 4] and all(out[k]["transmitters"] == k for k in out)
