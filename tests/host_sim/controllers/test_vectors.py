"""The PX4 gtest's vectors (host_sim/controllers/vectors.py): the host C build gives the same
words on the same inputs, the localisation vector is a real fit of its samples, and the inputs
exercise the ES and ARVA paths of the tick."""

import numpy as np
import pytest

from arva_es.codegen.layout import STATUS_ARVA_ACCEPTED, STATUS_ES_RAN, STATUS_INPUT_INVALID
from arva_es.host_sim.controllers import vectors
from tests.conftest import require_tool


@pytest.fixture(scope="module")
def paper_vectors(paper_design):
    return vectors.library_vectors(paper_design)


def test_host_c_build_gives_the_vector_words(paper_design, paper_vectors):
    require_tool("gcc", "SIL compiles the generated C")
    from arva_es.host_sim.controllers.locate_sil import LocateSIL
    from arva_es.host_sim.controllers.sil import SILController
    ctl = SILController(paper_design)
    ctl.reset()
    outs = np.array([ctl.tick(paper_vectors.inputs[k]) for k in range(vectors.TICKS)])
    assert outs.tobytes() == paper_vectors.outputs.tobytes()
    unit = LocateSIL(paper_design)
    unit.init()
    for s in paper_vectors.samples:
        unit.push(s[:3], s[3])
    est = np.zeros((), vectors.ESTIMATE_DTYPE)
    calls = next(c for c in range(1, vectors.LOCATE_MAX_CALLS + 1) if unit.step(est) & vectors._PUBLISHED)
    assert calls == paper_vectors.calls
    assert est.tobytes() == paper_vectors.estimate.tobytes()


def test_vectors_cover_the_es_and_sample_paths(paper_vectors):
    status = paper_vectors.outputs["status"]
    assert not np.any(status & STATUS_INPUT_INVALID)
    assert np.count_nonzero(status & STATUS_ES_RAN) >= 4
    assert np.count_nonzero(status & STATUS_ARVA_ACCEPTED) >= 4


def test_localisation_vector_finds_its_synthetic_transmitter(paper_design, paper_vectors):
    """The samples are a noise-free dipole at the configured victim: the published fit puts
    it there, confidently (a vector of a failed fit would test less of the unit)."""
    est = paper_vectors.estimate
    victim = np.asarray(paper_design.config.scenario.victim_ned_m)
    assert np.linalg.norm(np.asarray(est["transmitter_ned_m"], float) - victim) < 0.05
    assert est["radius_m"] < 0.35


def test_vectors_are_the_same_bytes_twice(paper_design, paper_vectors):
    again = vectors.library_vectors(paper_design)
    assert again.inputs.tobytes() == paper_vectors.inputs.tobytes()
    assert again.outputs.tobytes() == paper_vectors.outputs.tobytes()
    assert again.estimate.tobytes() == paper_vectors.estimate.tobytes()
