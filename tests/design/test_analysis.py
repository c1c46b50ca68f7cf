"""The batched frequency response the bandwidth check uses, against python-control's own."""

import numpy as np
import pytest

from arva_es.design.analysis import frequency_response
from arva_es.design.loops import reference_to_position


@pytest.mark.parametrize("name", ["roll", "vertical"])
def test_frequency_response_equals_python_control(paper_design, name):
    sys = reference_to_position(paper_design.loops[name])
    z = np.exp(1j * np.geomspace(1e-3, 3.0, 200) * sys.dt)
    np.testing.assert_allclose(frequency_response(sys, z), np.asarray(sys(z)).ravel(), rtol=1e-13)
    assert abs(frequency_response(sys, np.array([1.0 + 0j]))[0] - 1.0) < 1e-9   # internal model: T(1) = 1
