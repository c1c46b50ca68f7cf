"""Design -> C99 sources: render the templates, write them atomically, check committed output.

The templates (codegen/templates/, one per emitted file) see only what :func:`_context`
builds from the :class:`design.Design` and codegen/mathlib.py.  Output is deterministic:
no timestamps, stable ordering, ``\\n`` line endings.

Each file's preamble carries the configuration hash of exactly the values it is generated
from, so that a changed tuning value changes only the files that depend on it:

* ``arva_es_config.h``: ``Config.hash`` (every configuration value);
* ``arva_es.h``, ``arva_es.c``: the hash of the structural inputs only (loop state sizes,
  which loops carry an internal model, and ``llc_hz``, which the header prints), which no
  tuning value changes;
* ``arva_es_math.h``, ``arva_es_math.c``: the hash of an empty tuple, spelled out as
  "independent of the configuration".
"""

from __future__ import annotations

import functools
from importlib import metadata
from pathlib import Path

import jinja2
import numpy as np

from arva_es.design.config import values_hash
from arva_es.design.loop_structure import INTERNAL_MODEL_ORDER, LOOP_BY_NAME, LOOPS
from arva_es.errors import InputError, require_passing
from arva_es.files import check_output_dir, replace_folder

from . import layout, locate, mathlib
from .constants import (Constant, attitude_loops, c_float, design_constants, f32_decimal,
                        loop_has_internal_model, loop_sizes, rotor_products)
from .layout import INPUT_FIELDS, OUTPUT_FIELDS, STATE_FIELDS, STATUS_SAT_SHIFT

GENERATOR = "arva-es codegen"
TEMPLATE_DIR = Path(__file__).resolve().parent / "templates"
#: Committed output for configs/default.toml, the recommended configuration (a folder of the
#: source checkout).
DEFAULT_OUT = Path(__file__).resolve().parent.parent / "firmware" / "generated"


def checkout_root() -> Path | None:
    """Root of the source checkout this package runs from, or None for an installed wheel.

    ``firmware/generated/`` is the committed output of the checkout; an installed package
    has no such folder to write into, so ``arva-es generate`` then needs ``--out``.
    """
    root = Path(__file__).resolve().parent.parent
    return root if (root / "pyproject.toml").is_file() and (root / "firmware").is_dir() else None
#: Emitted file -> its template, in writing order.
FILES = {
    "arva_es_config.h": "arva_es_config.h.j2",
    "arva_es_math.h": "arva_es_math.h.j2",
    "arva_es_math.c": "arva_es_math.c.j2",
    "arva_es.h": "arva_es.h.j2",
    "arva_es.c": "arva_es.c.j2",
    "arva_es_locate.h": "arva_es_locate.h.j2",
    "arva_es_locate.c": "arva_es_locate.c.j2",
}
GROUP_TITLES = {
    "rates": "rates",
    "es": "extremum seeking (bounded update rate, forward Euler at the ES rate)",
    "arva": "ARVA sample validity and low-pass filter (at the ARVA rate)",
    "mission": "mission: strip search pattern and dig-point thresholds",
    "plane": "search plane: p_ned = R_P [x_p, y_p, 0] + O_P",
    "shaper": "reference shaper: speed, acceleration and jerk limits of the tracked reference",
    "llc": "low-level controller: protections",
    "rotors": "rotors as the vehicle makes them (mixer, clipping, lag): the blind-tick predictor's actuators",
    **{f"loop:{lp.name}": lp.title for lp in LOOPS},
}


def version() -> str:
    """Version of the installed arva-es package (written into every preamble)."""
    try:
        return metadata.version("arva-es")
    except metadata.PackageNotFoundError:  # pragma: no cover - running from a bare checkout
        return "0+unknown"


def lr_sum(terms) -> str:
    """C sum of ``terms`` added left to right, parenthesised as CONTROLLER.md writes it:
    ``["a", "b", "c"]`` -> ``(a + b) + c``; a product term is parenthesised too (MISRA C
    rule 12.1; the same operations): ``["a * x", "b"]`` -> ``(a * x) + b``."""
    terms = [f"({t})" if len(terms) > 1 and (" * " in t or " / " in t) else t for t in terms]
    out = terms[0]
    for i, t in enumerate(terms[1:]):
        out = f"{out if i == 0 else f'({out})'} + {t}"
    return out


@functools.cache
def make_environment() -> jinja2.Environment:
    """The one strict Jinja2 environment every template of the package is rendered with.

    Returns
    -------
    jinja2.Environment
        Templates of ``codegen/templates/`` and ``codegen/templates/px4/`` (searched in that
        order; their names do not overlap), ``StrictUndefined`` (a missing value is an
        error, never an empty string), ``trim_blocks``, ``lstrip_blocks``,
        ``keep_trailing_newline``, no autoescape; filters ``cf`` (:func:`c_float`) and
        ``f32`` (:func:`f32_decimal`), ``lr_sum`` (:func:`lr_sum`).
    """
    env = jinja2.Environment(loader=jinja2.FileSystemLoader([str(TEMPLATE_DIR),
                                                             str(TEMPLATE_DIR / "px4")]),
                             undefined=jinja2.StrictUndefined, trim_blocks=True,
                             lstrip_blocks=True, keep_trailing_newline=True,
                             autoescape=False)
    env.filters["cf"] = c_float
    env.filters["lr_sum"] = lr_sum
    env.filters["f32"] = f32_decimal
    return env


def structural_inputs(design) -> dict:
    """What arva_es.h and arva_es.c depend on: dimensions and the tick rate the header
    prints, no tuning values."""
    return {"loop_sizes": loop_sizes(design), "internal_model": loop_has_internal_model(design),
            "llc_hz": design.rates.llc_hz}


def file_hashes(design) -> dict[str, dict[str, str]]:
    """Per generated file, the configuration hash in its preamble and what it covers."""
    structural = values_hash(structural_inputs(design))[:16]
    independent = values_hash(())[:16]
    return {
        "arva_es_config.h": {"value": design.config.hash, "note": "all configuration values"},
        "arva_es.h": {"value": structural,
                      "note": "structural inputs only: loop sizes, internal models, llc_hz"},
        "arva_es.c": {"value": structural,
                      "note": "structural inputs only: loop sizes, internal models, llc_hz"},
        "arva_es_math.h": {"value": independent,
                           "note": "none: independent of the configuration, hash of ()"},
        "arva_es_math.c": {"value": independent,
                           "note": "none: independent of the configuration, hash of ()"},
        **{name: {"value": locate.file_hash(design),
                  "note": "the [locate] section, the ARVA field window and the search plane"}
           for name in ("arva_es_locate.h", "arva_es_locate.c")},
    }


def _math_constants() -> list[Constant]:
    out = []
    for name, value, doc in mathlib.constants():
        if isinstance(value, int):
            out.append(Constant(name, value, "int", doc, "math"))
        else:
            out.append(Constant(name, float(value), "real", doc, "math"))
    return out


def _loop_context(lp) -> dict:
    """What the templates know of one loop, from its declaration (design/loop_structure.py):
    sizes, its place, and per state role its index in z (``z``) and input word (``word``)."""
    return {"name": lp.name, "upper": lp.name.upper(), "n": lp.n_state, "n_plant": lp.n_plant,
            "has_im": lp.has_internal_model, "im_order": lp.im_order, "index": lp.index,
            "actuator": lp.actuator, "axis": lp.states[0].axis, "output": lp.output_word,
            "z": lp.role_index, "word": {s.role: s.word for s in lp.states},
            # the law's attitude words, through the pointers that are the input's or the prediction's
            "aword": {s.role: f"{'euler' if s.field == 'euler_rad' else 'rates'}[{s.axis}]"
                      for s in lp.states if s.role in ("angle", "rate")}}


#: The actuator word of each mixer column (T, tau_x, tau_y, tau_z).
_MIXER_WORDS = ("thrust_n", "torque_nm[0]", "torque_nm[1]", "torque_nm[2]")


def _rotor_context(design) -> dict:
    """The rotor step's products and, per rotor, its inverse-mixer row as one expression of
    them, summed left to right (codegen/constants.py, ``rotor_products``)."""
    products, rows = rotor_products(design)
    names = [f"p{c}_{k}" for c, k, _ in products]
    exprs = []
    for row in rows:
        (s0, i0), rest = row[0], row[1:]
        expr = names[i0] if s0 > 0 else f"(-{names[i0]})"
        for sign, i in rest:
            expr = f"({expr} {'+' if sign > 0 else '-'} {names[i]})"
        exprs.append(expr[1:-1] if expr.startswith("(") and rest else expr)
    return {"rotor_products": [{"var": n, "const": f"MIX_INV_{c}_{k}", "word": _MIXER_WORDS[c]}
                               for n, (c, k, _) in zip(names, products)],
            "rotor_rows": exprs}


def _context(design) -> dict:
    sizes, im = loop_sizes(design), loop_has_internal_model(design)
    declared = ({lp.name: lp.n_state for lp in LOOPS}, {lp.name: lp.has_internal_model for lp in LOOPS})
    if (sizes, im) != declared:
        raise ValueError(f"loop structure {sizes}, internal models {im} of the design differ "
                         f"from the declaration the templates are rendered from {declared}")
    loops = [_loop_context(lp) for lp in LOOPS]
    # the loops with the full cascade share one C function: one layout of z for all of them
    lateral = [lp for lp in loops if set(lp["z"]) == {"position", "velocity", "angle", "rate"}]
    if len({(lp["n_plant"], tuple(sorted(lp["z"].items()))) for lp in lateral}) != 1:
        raise ValueError("the lateral loops (position, velocity, angle, rate) must share one "
                         "state order; arva_es_lateral() serves them all")
    # loops whose internal models have the same binary32 constants share one update function
    # (the same Phi(omega) and G for every loop: one function, not copies the compiler folds)
    im_groups: dict[tuple, list[str]] = {}
    for lp in LOOPS:
        if lp.has_internal_model:
            ld = design.loops[lp.name]
            key = tuple(np.float32(np.asarray(ld.im_delta, dtype=float)).ravel().tolist()
                        + np.float32(np.asarray(ld.im_g_d, dtype=float)).ravel().tolist())
            im_groups.setdefault(key, []).append(lp.name)
    im_functions = [{"name": names[0], "upper": names[0].upper(), "loops": names,
                     "im_order": LOOP_BY_NAME[names[0]].im_order} for names in im_groups.values()]
    im_function_of = {n: f["name"] for f in im_functions for n in f["loops"]}
    groups: dict[str, list[Constant]] = {}
    for c in design_constants(design):
        groups.setdefault(c.group, []).append(c)
    return {
        "generator": GENERATOR,
        "version": version(),
        "config_name": Path(design.config.source).name if design.config.source else "<string>",
        "hashes": file_hashes(design),
        "constant_groups": list(groups.items()),
        "group_titles": GROUP_TITLES,
        "math_constants": _math_constants(),
        "trig_range": mathlib.TRIG_RANGE,
        "cbrt_ulp": mathlib.CBRT_MAX_ULP,
        "sin_ulp": mathlib.SIN_MAX_ULP,
        "cos_ulp": mathlib.COS_MAX_ULP,
        "cbrt_halley_steps": mathlib.CBRT_HALLEY_STEPS,
        "cbrt_domain": [f"{v:.0e}" for v in mathlib.CBRT_DOMAIN],
        "llc_hz": design.rates.llc_hz,
        "structs": [
            {"c_name": "arva_es_input_t", "fields": INPUT_FIELDS,
             "doc": "Measurements of one tick (all float; layout of host_sim INPUT_DTYPE)."},
            {"c_name": "arva_es_output_t", "fields": OUTPUT_FIELDS,
             "doc": "Commands and reference of one tick (layout of host_sim OUTPUT_DTYPE)."},
            {"c_name": "arva_es_state_t", "fields": STATE_FIELDS,
             "doc": "Caller-owned controller state (layout of host_sim STATE_DTYPE); "
                    "initialise with arva_es_init()."},
        ],
        "state_fields": STATE_FIELDS,
        "loops": loops,
        "loop_by_name": {lp["name"]: lp for lp in loops},
        "lateral_loops": lateral,
        "im_functions": im_functions,
        "im_function_of": im_function_of,
        "lateral": lateral[0],
        "n_loops": len(loops),
        "n_rotors": int(np.asarray(design.mixer).shape[1]),
        **_rotor_context(design),
        "attitude_loops": [next(c for c in loops if c["name"] == lp.name) for lp in attitude_loops()],
        "status_sat_shift": STATUS_SAT_SHIFT,
        "status_defines": layout.status_defines(),
        "mode_defines": layout.mode_defines(),
        "status_bits": {f.name: f"{f.first}..{f.first + f.width - 1}" for f in layout.STATUS_FIELDS},
        "im_order": INTERNAL_MODEL_ORDER,
        **locate.context(design),
    }


def generate_sources(design) -> dict[str, str]:
    """Render the C99 library of a design.

    Parameters
    ----------
    design : design.Design
        A design whose checks all pass.

    Returns
    -------
    dict of str to str
        File name -> file text, in the order of ``FILES``.

    Raises
    ------
    DesignRefused
        If ``design.ok`` is False; the message lists the failed checks.
    """
    require_passing(design, "no code generated")
    env = make_environment()
    ctx = _context(design)
    return {name: env.get_template(tpl).render(ctx) for name, tpl in FILES.items()}


def write_sources(design, out_dir: str | Path) -> list[Path]:
    """Generate and write the library into ``out_dir``, atomically.

    The folder is replaced as a whole once every file is complete
    (:func:`arva_es.files.replace_folder`), so a failure never leaves a half-written tree;
    other files already in ``out_dir`` are carried over unchanged (links as links).

    Parameters
    ----------
    design : design.Design
        A design whose checks all pass.
    out_dir : str or Path
        Destination folder (created if needed; a link to a folder is followed).

    Returns
    -------
    list of Path
        The written files, in the order of ``FILES``.

    Raises
    ------
    DesignRefused
        If the design fails a check (nothing is written).
    OutputPathError
        If ``out_dir`` cannot be written safely (nothing is written).
    """
    check_output_dir(out_dir)
    return replace_folder(out_dir, generate_sources(design))


def differing_files(design, out_dir: str | Path) -> list[str]:
    """Names of generated files that are missing from ``out_dir`` or differ from what the
    design produces (byte for byte)."""
    out = Path(out_dir)
    bad = []
    for name, text in generate_sources(design).items():
        path = out / name
        if not path.is_file() or path.read_bytes() != text.encode("utf-8"):
            bad.append(name)
    return bad


def output_folder(out: str | None) -> Path:
    """The folder ``arva-es generate`` writes or checks: ``--out``, else the checkout's
    ``firmware/generated/``; an installed package has none, so ``--out`` is then required."""
    if out:
        return Path(out)
    if checkout_root() is None:
        raise InputError("--out DIR is required outside a source checkout (an installed "
                         "package has no firmware/generated/ to write into)")
    return DEFAULT_OUT


def check_sources(design, out: Path) -> list[str]:
    """``arva-es generate --check``: the differing file names (empty: up to date)."""
    require_passing(design, "no code generated")
    return differing_files(design, out)
