"""Two plant ticks for the price of about one: casadi's C of the plant, rewritten on 2-lane vectors.

A campaign run flies the mission and, alongside it, the same run without the localisation
(host_sim/loops/closed_loop.c): two vehicles with the same plant, ticked at the same instants.  The
plant tick (:func:`arva_es.host_sim.plant.quadrotor.plant_c_source`, about 3 000 double operations,
most of a run's cost) is straight-line code, so both vehicles can go through it together, one
in each lane of a 2 x double SSE2 vector (plain x86-64, no ``-march``): packed add, multiply
and divide are the IEEE operations of the scalar code, lane by lane, so each lane gets the
bits of the scalar tick (a NaN aside: which NaN x86 returns, sign and payload, depends on the
operand order the compiler chose, in either code; a flight never gets one: the loop stops on a
non-finite command, and the clipped rotor forces keep the state finite).  The rewrite is made from casadi's own C text, statement by
statement, and refuses any statement it does not know (a new casadi version that prints
something else fails the build instead of flying other arithmetic):

* ``a=(b op c)``, ``a=(-b)``, ``a=(2.*b)``: the same expression on vectors;
* comparisons and ``!`` give the scalar code's 1.0 / 0.0 in each lane, ``c?x:0`` keeps the
  bits of ``x`` (or +0.0) per lane, with C's truth (non-zero, NaN included);
* ``casadi_fmin``, ``casadi_fmax``, ``atan2``, ``asin``, ``sqrt``: the same call for each lane;
* constants, inputs and outputs: per lane.
"""

from __future__ import annotations

import re

#: The function the rewrite defines (after casadi's code, which it reuses for its helpers).
PAIR_FUNCTION = "arva_plant_pair"
PAIR_SIGNATURE = (f"void {PAIR_FUNCTION}(const casadi_real **arg0, casadi_real **res0, "
                  "const casadi_real **arg1, casadi_real **res1)")

_V = r"a\d+"
_PRELUDE = """
typedef double cl_v2 __attribute__((vector_size(16)));
typedef long long cl_v2l __attribute__((vector_size(16)));
#define CL_V2_ONE ((cl_v2l)(cl_v2){1.0, 1.0})
"""
#: Calls of casadi's code that are made lane by lane (its own helpers and libm).
_CALLS = ("casadi_fmin", "casadi_fmax", "atan2", "asin", "sqrt")


class PlantPairError(RuntimeError):
    """casadi's C of the plant holds a statement the 2-lane rewrite does not know."""


def _lanes(call: str, args: list[str]) -> str:
    return "(cl_v2){" + ", ".join(f"{call}({', '.join(f'{a}[{i}]' for a in args)})" for i in (0, 1)) + "}"


def _expression(e: str) -> str:
    """The 2-lane form of the right-hand side ``e`` of one casadi statement."""
    if m := re.fullmatch(r"arg\[(\d+)\]\? arg\[\1\]\[(\d+)\] : 0", e):
        i, k = m.groups()
        return f"(cl_v2){{arg0[{i}] ? arg0[{i}][{k}] : 0, arg1[{i}] ? arg1[{i}][{k}] : 0}}"
    if re.fullmatch(r"-?(\d+\.\d*|\d*\.\d+)(e[-+]?\d+)?", e):
        return f"(cl_v2){{{e}, {e}}}"
    if m := re.fullmatch(rf"\(({_V})\?({_V}):0\)", e):
        return f"(cl_v2)((cl_v2l)({m[1]} != 0.) & (cl_v2l){m[2]})"
    if m := re.fullmatch(rf"\(!({_V})\)", e):
        return f"(cl_v2)((cl_v2l)({m[1]} == 0.) & CL_V2_ONE)"
    if m := re.fullmatch(rf"\(({_V})(<=|<|==|!=)({_V})\)", e):
        return f"(cl_v2)((cl_v2l)({m[1]} {m[2]} {m[3]}) & CL_V2_ONE)"
    if m := re.fullmatch(rf"casadi_sq\(({_V})\)", e):
        return f"({m[1]}*{m[1]})"
    if m := re.fullmatch(rf"(\w+)\(({_V}(?:,{_V})*)\)", e):
        if m[1] not in _CALLS:
            raise PlantPairError(f"unknown call {m[1]} in {e!r}")
        return _lanes(m[1], m[2].split(","))
    if re.fullmatch(rf"\((?:{_V}|2\.)[-+*/]{_V}\)|\(-{_V}\)", e):
        return e
    raise PlantPairError(f"unknown expression {e!r}")


def pair_source(code: str, function: str = "casadi_f0") -> str:
    """``code`` (casadi's C of the plant tick) followed by :data:`PAIR_SIGNATURE`.

    ``arva_plant_pair(arg0, res0, arg1, res1)`` is ``function(arg0, res0, ...)`` and
    ``function(arg1, res1, ...)``, the same bits, with both evaluated in the two lanes of one
    vector.

    Raises
    ------
    PlantPairError
        If ``function``'s body holds a statement outside the known forms.
    """
    start = code.find(f"static int {function}(")
    if start < 0:
        raise PlantPairError(f"no function {function} in the plant code")
    open_ = code.index("{", start) + 1
    close = code.index("\n}\n", open_)
    out = []
    for line in code[open_:close].split("\n"):
        s = line.strip()
        if not s or s == "return 0;":
            continue
        if s.startswith("casadi_real "):
            out.append("  cl_v2 " + s[len("casadi_real "):])
        elif m := re.fullmatch(rf"({_V})=(.*);", s):
            out.append(f"  {m[1]}={_expression(m[2])};")
        elif m := re.fullmatch(rf"if \(res\[(\d+)\]!=0\) res\[\1\]\[(\d+)\]=({_V});", s):
            i, k, v = m.groups()
            out.append(f"  if (res0[{i}]) res0[{i}][{k}]={v}[0];\n  if (res1[{i}]) res1[{i}][{k}]={v}[1];")
        else:
            raise PlantPairError(f"unknown statement {s!r}")
    return code + _PRELUDE + PAIR_SIGNATURE + "\n{\n" + "\n".join(out) + "\n}\n"


__all__ = ["pair_source", "PAIR_FUNCTION", "PAIR_SIGNATURE", "PlantPairError"]
