"""Transmitters: EN 300 718 timing enforced, pulses where the timing says, fields that add up."""

import numpy as np
import pytest

from arva_es.design.arva_field import dipole_field
from arva_es.host_sim.plant.transmitter import Transmitter, field_of

POS, AXIS = (1.0, 2.0, -3.0), (0.0, 0.0, 2.0)


@pytest.mark.parametrize("kw, match", [
    (dict(pulse_s=0.06), "out of EN 300 718 at pulse 0"),
    (dict(period_s=1.0, pulse_s=0.65), "out of EN 300 718"),          # pause 0.35 s
    (dict(period_s=0.65, pulse_s=0.1), "out of EN 300 718"),
    (dict(period_s=1.35), "out of EN 300 718"),
    (dict(carrier_hz=457_081.0), "carrier"),
    (dict(drift_s=2e-4), "drift_s"),
    (dict(phase_s=-0.1), "phase_s"),
    (dict(period_s=float("nan")), "finite"),
    (dict(moment_dir=(0.0, 0.0, 0.0)), "axis"),
    (dict(position_ned=(0.0, np.inf, 0.0)), "position"),
])
def test_out_of_standard_transmitters_are_refused(kw, match):
    args = dict(position_ned=POS, moment_dir=AXIS) | kw
    with pytest.raises(ValueError, match=match):
        Transmitter(**args)


def test_the_standard_s_extremes_are_accepted():
    Transmitter(POS, AXIS, period_s=0.7, pulse_s=0.07, carrier_hz=457_080.0, drift_s=-1e-4)
    Transmitter(POS, AXIS, period_s=1.3, pulse_s=0.9, carrier_hz=456_920.0)
    assert Transmitter(POS, AXIS).moment_dir == (0.0, 0.0, 1.0)


def test_pulses_start_and_end_where_the_timing_says_and_drift_lengthens_the_period():
    tx = Transmitter(POS, AXIS, period_s=0.9, pulse_s=0.08, phase_s=0.25, drift_s=5e-5)
    assert tx.pulse_at(0.2499) is None and tx.pulse_at(0.25) == 0
    assert tx.pulse_at(0.25 + 0.0799) == 0 and tx.pulse_at(0.25 + 0.0801) is None
    for n in (1, 10, 200):
        on = tx.onset(n)
        assert tx.onset(n) - tx.onset(n - 1) == pytest.approx(0.9 + 5e-5 * (n - 1), abs=1e-12)
        assert tx.pulse_at(on + 1e-9) == n and tx.pulse_at(on - 1e-9) is None
        assert tx.pulse_at(on + 0.0799) == n and tx.pulse_at(on + 0.0801) is None


def test_a_drift_that_leaves_the_standard_is_an_error_at_that_pulse():
    tx = Transmitter(POS, AXIS, period_s=1.29, pulse_s=0.1, drift_s=1e-4)   # 1.3 s after 100 pulses
    tx.pulse_at(tx.onset(100) + 0.01)
    with pytest.raises(ValueError, match="at pulse 101"):
        tx.pulse_at(tx.onset(101) + 0.01)


def test_the_field_of_several_is_the_sum_of_their_dipole_fields():
    a = Transmitter(POS, AXIS)
    b = Transmitter((3.0, 2.0, -3.0), (1.0, 1.0, 0.0), period_s=1.1)
    p = np.array([[5.0, -4.0, 2.0], [0.0, 0.0, 7.0]])
    np.testing.assert_array_equal(a.field(p), dipole_field(p - np.array(POS), np.array([0.0, 0.0, 1.0])))
    np.testing.assert_allclose(field_of([a, b], p), a.field(p) + b.field(p), rtol=0, atol=0)
    assert not np.allclose(field_of([a, b], p), a.field(p))
