"""Cost and footprint of the controller on the Cortex-M4F: instructions per tick (measured
under unicorn over a recorded closed-loop scenario), flash, static RAM and worst stack, for
-O2 and -Os, and the cost of the same sources built in double precision.

Neither emulator counts cycles; the budget share assumes one cycle per instruction at
168 MHz and is labelled as an estimate (a Cortex-M4 needs more for loads, branches and
divisions, fewer never).  The inputs are recorded by the caller (``arva-es firmware-metrics``
flies the host build in closed loop, host_sim), so that firmware imports nothing downstream.
"""

from __future__ import annotations

import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from arva_es.codegen.generator import generate_sources
from arva_es.codegen.layout import (OUTPUT_DTYPE, STATUS_ARVA_ACCEPTED, STATUS_ARVA_REJECTED,
                                    STATUS_ES_RAN, STATUS_INPUT_INVALID)
from arva_es.codegen.toolchain import ARM_LD, ARM_SIZE

from .build import OPT_LEVELS, FirmwareImage, build_image, find_tool
from .pil import PILController
from .stack_usage import read_call_graph, worst_stack

#: Clock of the STM32F427 of the paper's Pixhawk 2 Cube.
CPU_HZ = 168e6
#: Tick classes, by the status bits the tick reported (firmware/CONTROLLER.md).
TICK_CLASSES = ("llc_tick", "es_tick", "arva_sample")
#: The flight budgets, checked at every level of OPT_LEVELS (PX4's
#: NuttX flight builds use -Os): low-level tick <= 1000 instructions, ES tick <= 1500 (with or
#: without an ARVA sample: a sample tick is an ES tick), flash <= 8 KiB, stack <= 256 B; static
#: RAM <= 512 B.  Instruction budgets hold for the worst tick of the class, not its mean.
TARGETS = {"llc_tick": 1000, "es_tick": 1500, "arva_sample": 1500, "flash_bytes": 8 * 1024,
           "ram_bytes": 512, "stack_bytes": 256}
ENTRY_POINT = "arva_es_tick"


@dataclass(frozen=True)
class TickCounts:
    """Instructions of every ``arva_es_tick`` call of a replay and the status it returned."""

    instructions: np.ndarray   # (n,) int
    status: np.ndarray         # (n,) uint32
    outputs: np.ndarray        # (n,) OUTPUT_DTYPE


def classify_ticks(status: np.ndarray) -> dict[str, np.ndarray]:
    """Masks of the tick classes: ``arva_sample`` (a sample was flagged, accepted or rejected;
    in the paper's rates it coincides with an ES step), ``es_tick`` (the ES ran, no sample),
    ``llc_tick`` (neither: the low-level step alone).  Ticks whose input was rejected
    (``INPUT_INVALID``: the short safe-output path) belong to none of them, so that a run
    in which the vehicle left the valid input range does not flatter the means."""
    status = np.asarray(status, dtype=np.uint32)
    valid = (status & STATUS_INPUT_INVALID) == 0
    arva = ((status & (STATUS_ARVA_ACCEPTED | STATUS_ARVA_REJECTED)) != 0) & valid
    es = ((status & STATUS_ES_RAN) != 0) & ~arva & valid
    return {"llc_tick": valid & ~arva & ~es, "es_tick": es, "arva_sample": arva}


def input_invalid_ticks(status: np.ndarray) -> int:
    """Ticks whose input the controller rejected (excluded from the instruction classes)."""
    return int(np.count_nonzero(np.asarray(status, dtype=np.uint32) & STATUS_INPUT_INVALID))


def instruction_stats(counts: TickCounts) -> dict[str, dict[str, float]]:
    """Mean and worst instructions per tick class (None where a class never occurred)."""
    out = {}
    for name, mask in classify_ticks(counts.status).items():
        sel = counts.instructions[mask]
        out[name] = ({"mean": round(float(sel.mean()), 1), "max": int(sel.max()),
                      "ticks": int(sel.size)} if sel.size else
                     {"mean": None, "max": None, "ticks": 0})
    return out


#: Ticks between two calls of a ``progress`` callback (emulation runs a few thousand per second).
PROGRESS_EVERY = 500


def replay_counts(design, inputs: np.ndarray, opt: str, real: str = "float",
                  sources: dict[str, str] | None = None, progress=None) -> TickCounts:
    """Replay recorded inputs through the ARM build under unicorn, counting instructions.

    ``progress(n)``, if given, is told every :data:`PROGRESS_EVERY` ticks how many were replayed.
    """
    pil = PILController(design, opt=opt, count_instructions=True, real=real, sources=sources)
    n = len(inputs)
    instr = np.empty(n, dtype=np.int64)
    outputs = np.empty(n, dtype=OUTPUT_DTYPE)
    for k in range(n):
        outputs[k] = pil.tick(inputs[k])
        instr[k] = pil.last_instructions
        if progress is not None and (k + 1) % PROGRESS_EVERY == 0:
            progress(PROGRESS_EVERY)
    if progress is not None and n % PROGRESS_EVERY:
        progress(n % PROGRESS_EVERY)
    return TickCounts(instructions=instr, status=outputs["status"].copy(), outputs=outputs)


#: Library objects that are not the controller: the localisation unit reports its own
#: footprint (firmware/locate_metrics.py), so the controller's budget does not carry it.
NOT_CONTROLLER = ("arva_es_locate",)
#: The controller functions a flight build calls (the PX4 module's glue:
#: codegen/templates/px4; tests/firmware/test_metrics.py reads the generated module and checks
#: that it calls exactly these).  The other public functions of arva_es.h (the ES step, the
#: sample step, the plane transforms) exist for host-side tests and are not in the flown image.
FLIGHT_ENTRY_POINTS = ("arva_es_init", "arva_es_reset", "arva_es_tick")


def _size(paths) -> tuple[int, int, int]:
    """Summed text (with rodata), data and bss of ``paths`` (``arm-none-eabi-size``, Berkeley)."""
    res = subprocess.run([find_tool(ARM_SIZE), *map(str, paths)], capture_output=True,
                         text=True, check=True)
    text = data = bss = 0
    for line in res.stdout.splitlines()[1:]:
        cols = line.split()
        if len(cols) >= 3 and cols[0].isdigit():
            text, data, bss = text + int(cols[0]), data + int(cols[1]), bss + int(cols[2])
    return text, data, bss


def footprint(image: FirmwareImage) -> dict[str, int]:
    """Flash (text + rodata + data initialisers) and static RAM (data + bss) the controller
    costs in a flight build: its library objects (all but :data:`NOT_CONTROLLER`) linked
    with ``--gc-sections`` from :data:`FLIGHT_ENTRY_POINTS` (the objects are compiled with
    ``-ffunction-sections -fdata-sections``), so that what the linker of a flight image
    discards is not counted; ``object_flash_bytes`` is the unlinked sum of the objects."""
    objects = [p for p in image.library_objects if p.stem not in NOT_CONTROLLER]
    undefined = [arg for name in FLIGHT_ENTRY_POINTS for arg in ("-u", name)]
    with tempfile.TemporaryDirectory() as tmp:
        linked = Path(tmp) / "controller.o"
        subprocess.run([find_tool(ARM_LD), "-r", "--gc-sections", *undefined,
                        *map(str, objects), "-o", str(linked)],
                       capture_output=True, text=True, check=True)
        text, data, bss = _size([linked])
    obj_text, obj_data, _ = _size(objects)
    return {"flash_bytes": text + data, "ram_bytes": data + bss,
            "object_flash_bytes": obj_text + obj_data}


def stack_depth(image: FirmwareImage):
    """Worst stack path from ``arva_es_tick`` over the library's call graph."""
    return worst_stack(read_call_graph(image.call_graphs), ENTRY_POINT)


def budget_share_pct(worst_instructions: int, tick_s: float) -> float:
    """Share of one tick period at :data:`CPU_HZ`, one cycle per instruction (an estimate)."""
    return round(100.0 * worst_instructions / (CPU_HZ * tick_s), 3)


def budget_check(entry: dict) -> dict[str, dict]:
    """Every :data:`TARGETS` budget against one optimisation level's figures (``measure``'s
    entry): ``{name: {"value", "target", "ok"}}``; the worst tick of each class is what
    counts, a class that never occurred is not judged (``ok`` None)."""
    out = {}
    for name, target in TARGETS.items():
        value = entry["instructions"][name]["max"] if name in TICK_CLASSES else entry[name]
        out[name] = {"value": value, "target": target,
                     "ok": None if value is None else bool(value <= target)}
    if not entry.get("stack_bounded", True):
        out["stack_bytes"]["ok"] = False     # a recursive or indirect path has no bound
    return out


def within_budget(m: dict) -> bool:
    """True if every judged budget holds at every optimisation level of ``measure``'s result."""
    return all(c["ok"] is not False for opt in OPT_LEVELS for c in m[opt]["budget"].values())


#: Replays of the recorded ticks :func:`measure` makes (one per level of OPT_LEVELS, and the
#: double-precision build): a progress bar's total is this times the ticks.
REPLAYS = len(OPT_LEVELS) + 1


def measure(design, inputs: np.ndarray, reference_outputs: np.ndarray | None = None,
            progress=None) -> dict:
    """All metrics for recorded inputs (``INPUT_DTYPE`` records of a closed-loop run).

    Parameters
    ----------
    design : design.Design
    inputs : ndarray
        Recorded controller inputs, one per tick.
    reference_outputs : ndarray, optional
        The outputs the host (SIL) produced for them; when given, every float build's
        outputs are compared with them bit for bit (``mismatched_words``).
    progress : callable, optional
        ``progress(n)``: n more ticks replayed (:data:`REPLAYS` x ``len(inputs)`` in all).

    Returns
    -------
    dict
        ``{"Os": {...}, "O2": {...}, "double_over_float": {...}, ...}`` (module doc).
    """
    sources = generate_sources(design)    # one generation for every build of this run
    result: dict = {}
    for opt in OPT_LEVELS:
        counts = replay_counts(design, inputs, opt, sources=sources, progress=progress)
        image = build_image(sources, opt=opt)
        stack = stack_depth(image)
        entry = {"instructions": instruction_stats(counts),
                 "input_invalid_ticks": input_invalid_ticks(counts.status), **footprint(image),
                 "stack_bytes": stack.bytes, "stack_path": list(stack.path),
                 "stack_bounded": stack.bounded and not stack.unknown,
                 "budget_share_pct": budget_share_pct(int(counts.instructions.max()),
                                                      design.rates.ts_llc)}
        entry["budget"] = budget_check(entry)
        if reference_outputs is not None:
            a = counts.outputs.view(np.uint32).reshape(len(inputs), -1)
            b = np.ascontiguousarray(reference_outputs).view(np.uint32).reshape(len(inputs), -1)
            entry["mismatched_words"] = int(np.count_nonzero(a != b))
        result[opt] = entry
    ref_opt = "O2"
    double = instruction_stats(replay_counts(design, inputs, ref_opt, real="double",
                                             sources=sources, progress=progress))
    flt = result[ref_opt]["instructions"]
    result["double_over_float"] = {
        name: (round(double[name]["mean"] / flt[name]["mean"], 2)
               if double[name]["mean"] and flt[name]["mean"] else None)
        for name in TICK_CLASSES}
    result["double_over_float"]["opt"] = ref_opt
    result["double_instructions"] = double
    result["ticks"] = int(len(inputs))
    result["budget_note"] = (f"estimate: worst tick instructions / ({CPU_HZ / 1e6:.0f} MHz x "
                             f"{design.rates.ts_llc * 1e3:g} ms), one cycle per instruction")
    result["targets"] = TARGETS
    return result


def format_report(m: dict) -> str:
    """Human-readable table of :func:`measure`'s result, with the targets."""
    lines = [f"Cortex-M4F cost over {m['ticks']} ticks (instructions per arva_es_tick call)"]
    for opt in OPT_LEVELS:
        e = m[opt]
        b = e["budget"]
        lines.append(f"-{opt}:")
        for name in TICK_CLASSES:
            s = e["instructions"][name]
            lines.append(f"  {name:12s} mean {s['mean']!s:>8}  max {s['max']!s:>6}  "
                         f"({s['ticks']} ticks)  target max <= {TARGETS[name]} "
                         f"{_verdict(b[name])}")
        lines.append(f"  flash {e['flash_bytes']} B linked (<= {TARGETS['flash_bytes']} "
                     f"{_verdict(b['flash_bytes'])}; objects {e['object_flash_bytes']} B), static RAM {e['ram_bytes']} B "
                     f"(<= {TARGETS['ram_bytes']} {_verdict(b['ram_bytes'])}), stack "
                     f"{e['stack_bytes']} B (<= {TARGETS['stack_bytes']} "
                     f"{_verdict(b['stack_bytes'])}; {' > '.join(e['stack_path'])})")
        if e["input_invalid_ticks"]:
            lines.append(f"  WARNING: {e['input_invalid_ticks']} ticks had rejected inputs (the "
                         "closed loop left the valid range); they are excluded above")
        lines.append(f"  budget {e['budget_share_pct']} % of the tick ({m['budget_note']})")
        if "mismatched_words" in e:
            lines.append(f"  outputs vs host SIL: {e['mismatched_words']} mismatched words")
    d = m["double_over_float"]
    lines.append(f"double / float instructions (-{d['opt']}): "
                 + ", ".join(f"{k} {d[k]}" for k in TICK_CLASSES))
    over = [f"-{opt} {name}" for opt in OPT_LEVELS for name, c in m[opt]["budget"].items()
            if c["ok"] is False]
    lines.append("budget: " + ("OVER at " + ", ".join(over) if over else
                               "every target met at " + ", ".join(f"-{o}" for o in OPT_LEVELS)))
    return "\n".join(lines)


def _verdict(check: dict) -> str:
    return {True: "ok", False: "OVER", None: "-"}[check["ok"]]
