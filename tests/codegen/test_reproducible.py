"""Generated files are a function of the configuration only, not of the machine's BLAS.

A different LAPACK/OpenBLAS kernel changes the design's doubles in the last bits (relative
~1e-12 observed between mathematically equal gains).  Perturbing every value the generator
prints by a relative NOISE_REL, with either sign, must leave every byte as it is; the design
check ``binary32_rounding`` is what makes that hold.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from arva_es.codegen import generator
from arva_es.codegen.constants import design_constants
from arva_es.design.binary32 import NOISE_REL, firmware_values, rounding_check, rounding_margin

from .helpers import GENERATED


def _signs(kind: str, n: int) -> np.ndarray:
    if kind == "random":
        return np.random.default_rng(11).choice([-1.0, 1.0], n)
    return np.full(n, {"up": 1.0, "down": -1.0}[kind])


@pytest.mark.parametrize("kind", ["up", "down", "random"])
def test_perturbed_values_give_byte_identical_output(default_design, monkeypatch, kind):
    real_constants, real_math = generator.design_constants, generator._math_constants

    def perturb(constants):
        signs = _signs(kind, len(constants))
        return [dataclasses.replace(c, value=c.value * (1.0 + s * NOISE_REL))
                if c.kind == "real" else c for c, s in zip(constants, signs)]

    monkeypatch.setattr(generator, "design_constants", lambda d: perturb(real_constants(d)))
    monkeypatch.setattr(generator, "_math_constants", lambda: perturb(real_math()))
    perturbed = generator.generate_sources(default_design)
    changed = [c for c in generator.design_constants(default_design) if c.kind == "real"]
    assert any(c.value != o.value for c, o in zip(changed, real_constants(default_design)))
    for name, text in perturbed.items():
        assert text.encode("utf-8") == (GENERATED / name).read_bytes(), name


def test_every_printed_design_value_is_covered_by_the_check(paper_design):
    """The check's list (design layer) holds every real constant codegen prints from the design."""
    covered = {abs(v) for v in firmware_values(paper_design).values()}
    exact = {abs(v) for v in (np.pi, 2 * np.pi, 1e5, 100.0, 2 * np.pi, 50.0)}  # no BLAS in these
    missing = [c.name for c in design_constants(paper_design)
               if c.kind == "real" and abs(c.value) not in covered | exact]
    assert missing == []


def test_paper_design_is_clear_of_rounding_boundaries(paper_design):
    check = {c.name: c for c in paper_design.checks}["binary32_rounding"]
    assert check.ok, check.detail
    assert "none underflows" in check.detail


def test_margin_is_zero_on_a_boundary_and_half_an_ulp_on_a_float():
    f = np.float32(0.07)
    mid = 0.5 * (float(f) + float(np.nextafter(f, np.float32(1.0))))
    assert rounding_margin(mid) == 0.0
    assert rounding_margin(float(f)) == pytest.approx(0.5 * float(np.spacing(f)) / float(f), rel=1e-12)
    assert rounding_margin(0.0) == np.inf


def test_a_value_near_a_boundary_fails_the_check_by_name(paper_design):
    f = np.float32(paper_design.es.kappa)
    mid = 0.5 * (float(f) + float(np.nextafter(f, np.float32(1.0))))
    near = dataclasses.replace(paper_design, es=dataclasses.replace(paper_design.es,
                                                                    kappa=mid * (1 + 1e-13)))
    check = rounding_check(near)
    assert not check.ok and "es.kappa" in check.detail and "depend on the machine" in check.detail


def test_an_underflowing_value_fails_the_check(paper_design):
    tiny = dataclasses.replace(paper_design, arva=dataclasses.replace(paper_design.arva,
                                                                      min_field=1e-40))
    check = rounding_check(tiny)
    assert not check.ok and "arva.min_field" in check.detail


# --------------------------------------------------------------------------- PX4 module

def _perturbed(value, sign):
    """``value`` with every float in it moved by a relative NOISE_REL (ints unchanged)."""
    if isinstance(value, float):
        return value * (1.0 + sign * NOISE_REL)
    if isinstance(value, tuple):
        return tuple(_perturbed(v, sign) for v in value)
    if isinstance(value, dict):
        return {k: _perturbed(v, sign) for k, v in value.items()}
    return value


def _floats(value):
    if isinstance(value, float):
        yield value
    elif isinstance(value, (tuple, list)):
        for v in value:
            yield from _floats(v)
    elif isinstance(value, dict):
        for v in value.values():
            yield from _floats(v)


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_perturbed_values_give_a_byte_identical_px4_module(paper_design, monkeypatch, sign):
    """Every design value the PX4 module prints (ModuleSpec) and every library constant,
    moved by +-NOISE_REL as another BLAS kernel would: the module folder is unchanged."""
    from arva_es.codegen import px4
    reference = px4.render_module(paper_design)
    real_spec, real_constants = px4.module_spec, generator.design_constants

    def spec(design, name=px4.DEFAULT_NAME):
        s = real_spec(design, name)
        return dataclasses.replace(s, **{f.name: _perturbed(getattr(s, f.name), sign)
                                         for f in dataclasses.fields(s)})

    monkeypatch.setattr(px4, "module_spec", spec)
    monkeypatch.setattr(generator, "design_constants", lambda d: [
        dataclasses.replace(c, value=c.value * (1.0 + sign * NOISE_REL)) if c.kind == "real" else c
        for c in real_constants(d)])
    assert px4.module_spec(paper_design).torque_scale_nm != real_spec(paper_design).torque_scale_nm
    perturbed = px4.render_module(paper_design)
    assert perturbed.keys() == reference.keys()
    for name in reference:
        assert perturbed[name] == reference[name], name


#: ModuleSpec fields computed from integers, configuration values and module constants by
#: exact or correctly rounded arithmetic (no linear algebra, no libm).
PX4_EXACT_FIELDS = ("lib_timeout_s", "sig_timeout_default_s", "sig_timeout_max_s", "plane_tol_rad",
                    "plane_tol_m", "alpha_tol", "min_height_default_m", "plane_rpy_rad", "rotors",
                    "moment_constant", "alpha_max", "es_omega", "alpha_param_min", "alpha_param_max",
                    "dig_report_move_m")


def test_every_printed_px4_value_is_covered_by_the_check(paper_design):
    from arva_es.codegen import px4
    spec = px4.module_spec(paper_design)
    covered = {abs(v) for v in firmware_values(paper_design).values()}
    missing = [f.name for f in dataclasses.fields(spec) if f.name not in PX4_EXACT_FIELDS
               and any(abs(v) not in covered for v in _floats(getattr(spec, f.name)))]
    assert missing == []
    assert "px4.torque_per_unit[2]" in firmware_values(paper_design)


def test_px4_design_header_prints_values_as_the_library_does(paper_design):
    from arva_es.codegen import px4
    from arva_es.codegen.constants import c_float, f32_decimal
    header = px4.render_module(paper_design)["arva_px4_design.h"]
    scale = px4.px4_torque_per_unit(paper_design)[0]
    assert f"#define ARVA_PX4_TORQUE_SCALE_X_NM {c_float(scale)} /* {f32_decimal(scale)} */" in header
    assert np.float32(f32_decimal(scale)) == np.float32(scale)


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_receiver_simulator_is_libm_independent(paper_design, sign):
    """The simulator's transmitter axis (libm sin/cos) moved by 1e-14 relative - 100x the last-bit
    difference between libm builds: the generated simulator is unchanged, and the paper's
    axis is printed with room to spare from a SIM_DIGITS rounding boundary."""
    import decimal
    from arva_es.codegen import px4
    reference = px4.render_sim_receiver(paper_design)
    geo = paper_design.geometry
    moved = dataclasses.replace(geo, moment_dir_ned=geo.moment_dir_ned * (1.0 + sign * 1e-14))
    perturbed = px4.render_sim_receiver(dataclasses.replace(paper_design, geometry=moved))
    assert perturbed == reference
    assert "MOMENT_DIR_NED" in "".join(reference.values())
    for x in geo.moment_dir_ned:
        text = px4.libm_safe_decimal(x)
        assert abs(float(text) - x) <= 0.5 * 10.0 ** (math.floor(math.log10(abs(x))) - px4.SIM_DIGITS + 1) if x else text.endswith("0.0")
        if x != 0.0:            # distance to the nearest rounding boundary, relative
            step = decimal.Decimal(1).scaleb(decimal.Decimal(abs(x)).adjusted() - px4.SIM_DIGITS + 1)
            frac = (decimal.Decimal(abs(x)) / step) % 1
            assert abs(frac - decimal.Decimal("0.5")) * step / decimal.Decimal(abs(x)) > decimal.Decimal("1e-13")


def test_libm_safe_decimal_is_a_cxx_double_literal():
    from arva_es.codegen.px4 import libm_safe_decimal
    assert [libm_safe_decimal(x) for x in (0.0, -0.0, 1.0, -0.7071067811865476, 2.5e-20)] == \
        ["0.0", "-0.0", "1.0", "-0.707106781187", "2.5e-20"]
