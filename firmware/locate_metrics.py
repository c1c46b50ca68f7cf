"""Cost of the localisation unit on the Cortex-M4F: instructions per push and per work-step
call (worst case and mean, by what the call did), instructions per second of flight, stack
and flash, measured under unicorn over the samples of a recorded closed-loop run.

Like the controller's figures (firmware/metrics.py), the share of the CPU is an
estimate at one cycle per instruction at 168 MHz; each count includes the few instructions
of the harness wrapper (firmware/target/locate_pil.c).
"""

from __future__ import annotations

import subprocess

import numpy as np

from arva_es.codegen import locate as spec
from arva_es.codegen.toolchain import ARM_SIZE

from .build import OPT_LEVELS, find_tool
from .locate_pil import LocatePIL
from .metrics import CPU_HZ, PROGRESS_EVERY
from .stack_usage import read_call_graph, worst_stack

ENTRY_POINTS = ("arva_es_locate_push", "arva_es_locate_step")
_BIT = {k: 1 << b for k, b in spec.STEP_BITS.items()}


def _classify(bits: int) -> str:
    if bits & _BIT["PUBLISHED"] or bits & _BIT["FIT_FAILED"]:
        return "cycle_end"
    if bits & _BIT["ITERATION"]:
        return "iteration"
    if bits & _BIT["ROWS"]:
        return "rows"
    if bits & _BIT["CYCLE_STARTED"]:
        return "cycle_start"
    return "waiting"


def _stats(values) -> dict:
    v = np.asarray(values, dtype=np.int64)
    return ({"calls": int(v.size), "mean": round(float(v.mean()), 1), "max": int(v.max())}
            if v.size else {"calls": 0, "mean": None, "max": None})


def _flash(image) -> int:
    """Flash of arva_es_locate.o (text + data; the math routines it shares are counted with
    the controller)."""
    size = find_tool(ARM_SIZE)
    obj = [o for o in image.library_objects if o.name == "arva_es_locate.o"]
    out = subprocess.run([size, str(obj[0])], capture_output=True, text=True, check=True).stdout
    cols = out.splitlines()[1].split()
    return int(cols[0]) + int(cols[1])


def measure_locate(design, inputs: np.ndarray, progress=None) -> dict:
    """Replay the samples of ``inputs`` (INPUT_DTYPE, one per tick) through the ARM build of
    the unit at -O2 and -Os, pushing on ``arva_new`` ticks and stepping at ``locate.work_hz``.

    ``progress(n)``, if given, is told how many more ticks were replayed (``len(OPT_LEVELS)``
    x ``len(inputs)`` in all)."""
    every = design.rates.llc_hz // design.config.locate.work_hz
    duration = len(inputs) * design.rates.ts_llc
    new = inputs["arva_new"] != 0
    est = np.zeros((), spec.ESTIMATE_DTYPE)
    out: dict = {"work_hz": design.config.locate.work_hz, "duration_s": duration,
                 "state_bytes": int(spec.state_dtype(design.config).itemsize),
                 "estimate_bytes": int(spec.ESTIMATE_DTYPE.itemsize),
                 "max_transmitters": design.config.locate.max_transmitters,
                 "tracks_state_bytes": int(spec.tracks_dtype(design.config).itemsize)}
    for opt in OPT_LEVELS:
        unit = LocatePIL(design, opt=opt)
        push, steps = [], {}
        total = 0
        published = 0
        for k in range(len(inputs)):
            if new[k]:
                unit.push(inputs["pos_ned_m"][k], inputs["field_strength"][k])
                push.append(unit.last_instructions)
                total += unit.last_instructions
            if k % every == 0:
                bits = unit.step(est)
                steps.setdefault(_classify(bits), []).append(unit.last_instructions)
                total += unit.last_instructions
                published += bool(bits & _BIT["PUBLISHED"])
            if progress is not None and (k + 1) % PROGRESS_EVERY == 0:
                progress(PROGRESS_EVERY)
        if progress is not None and len(inputs) % PROGRESS_EVERY:
            progress(len(inputs) % PROGRESS_EVERY)
        all_steps = [v for vs in steps.values() for v in vs]
        graph = read_call_graph(unit.image.call_graphs)
        stacks = {fn: worst_stack(graph, fn) for fn in ENTRY_POINTS}
        out[opt] = {
            "push": _stats(push),
            "step": _stats(all_steps),
            "step_by_kind": {kind: _stats(v) for kind, v in sorted(steps.items())},
            "instructions_per_s": round(total / duration, 0),
            "cpu_share_pct": round(100.0 * total / duration / CPU_HZ, 3),
            "worst_call_us": round(1e6 * max(all_steps + push) / CPU_HZ, 1),
            "estimates_published": published,
            "flash_bytes": _flash(unit.image),
            "stack_bytes": {fn: s.bytes for fn, s in stacks.items()},
            "stack_bounded": all(s.bounded and not s.unknown for s in stacks.values()),
        }
    return out


def format_locate(m: dict) -> str:
    """Human-readable lines of :func:`measure_locate`'s result."""
    lines = [f"localisation unit (arva_es_locate): work step at {m['work_hz']} Hz over "
             f"{m['duration_s']:.0f} s, state {m['state_bytes']} B (caller-owned RAM)",
             f"tracks (arva_es_locate_tracks_t, locate.max_transmitters = {m['max_transmitters']}): "
             f"{m['tracks_state_bytes']} B caller-owned RAM, a fit state and an estimate per slot"]
    for opt in OPT_LEVELS:
        e = m[opt]
        lines.append(f"-{opt}: push mean {e['push']['mean']} max {e['push']['max']}; "
                     f"step mean {e['step']['mean']} max {e['step']['max']} instructions "
                     f"({e['worst_call_us']} us at 168 MHz, 1 cycle/instruction)")
        lines.append(f"  {e['instructions_per_s']:.0f} instructions per second of flight "
                     f"({e['cpu_share_pct']} % of the CPU), {e['estimates_published']} estimates, "
                     f"flash {e['flash_bytes']} B, stack "
                     + ", ".join(f"{k} {v} B" for k, v in e["stack_bytes"].items()))
    return "\n".join(lines)
