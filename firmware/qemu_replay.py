"""Whole-image replay on QEMU's ``netduinoplus2`` (STM32F405, Cortex-M4F).

The image boots from its reset vector (startup code: FPU enable, ``.data``/``.bss``), the
replay harness (``firmware/target/pil_replay.c``) reads the recorded inputs from a host file
through semihosting, calls ``arva_es_tick`` once per record and writes the outputs and the
final state back.  This runs what unicorn cannot check: the startup code itself (a missing
FPU enable faults here) and the whole image as it would boot.
"""

from __future__ import annotations

import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .build import FirmwareImage, find_tool

QEMU = "qemu-system-arm"
MACHINE = "netduinoplus2"
INPUT_FILE, OUTPUT_FILE, STATE_FILE = "pil_inputs.bin", "pil_outputs.bin", "pil_state.bin"


class QemuReplayError(RuntimeError):
    """QEMU failed, timed out, or the image did not produce complete results."""


@dataclass(frozen=True)
class ReplayResult:
    outputs: np.ndarray   # one record per input record
    state: np.ndarray     # 0-d, the state after the last tick


def qemu_command(elf: Path) -> list[str]:
    """The QEMU command line that boots an image with host semihosting."""
    return [find_tool(QEMU), "-M", MACHINE, "-nographic", "-monitor", "none",
            "-semihosting-config", "enable=on,target=native", "-kernel", str(elf)]


def replay(image: FirmwareImage, inputs: np.ndarray, output_dtype: np.dtype,
           state_dtype: np.dtype, timeout_s: float = 120.0) -> ReplayResult:
    """Boot the image under QEMU and replay input records through ``arva_es_tick``.

    Parameters
    ----------
    image : FirmwareImage
        An image linked with the replay harness (:func:`firmware.build.build_design_image`).
    inputs : ndarray
        Input records whose bytes are the C ``arva_es_input_t`` structs.
    output_dtype, state_dtype : numpy.dtype
        Layouts of ``arva_es_output_t`` and ``arva_es_state_t``.
    timeout_s : float
        Wall-clock limit of the QEMU run.

    Returns
    -------
    ReplayResult

    Raises
    ------
    QemuReplayError
        On a non-zero exit (a fault ends the run with an error exit), a timeout, or output
        files of the wrong size.
    """
    records = np.ascontiguousarray(inputs).reshape(-1)
    cmd = qemu_command(image.elf)
    with tempfile.TemporaryDirectory(prefix="arva-es-qemu-") as tmp:
        work = Path(tmp)
        (work / INPUT_FILE).write_bytes(records.tobytes())
        try:
            proc = subprocess.run(cmd, cwd=work, stdin=subprocess.DEVNULL, capture_output=True,
                                  text=True, timeout=timeout_s)
        except subprocess.TimeoutExpired as exc:
            raise QemuReplayError(f"QEMU did not finish within {timeout_s} s "
                                  f"({len(records)} records): {' '.join(cmd)}") from exc
        if proc.returncode != 0:
            raise QemuReplayError(f"QEMU exited with {proc.returncode} (the image faulted or "
                                  f"its harness failed): {' '.join(cmd)}\n{proc.stdout}{proc.stderr}")
        out_path, state_path = work / OUTPUT_FILE, work / STATE_FILE
        if not out_path.is_file() or not state_path.is_file():
            raise QemuReplayError("the image exited without writing its result files")
        out_bytes, state_bytes = out_path.read_bytes(), state_path.read_bytes()
    if len(out_bytes) != len(records) * output_dtype.itemsize:
        raise QemuReplayError(f"{len(out_bytes)} output bytes for {len(records)} records of "
                              f"{output_dtype.itemsize} bytes")
    if len(state_bytes) != state_dtype.itemsize:
        raise QemuReplayError(f"state file has {len(state_bytes)} bytes, expected "
                              f"{state_dtype.itemsize}")
    return ReplayResult(outputs=np.frombuffer(out_bytes, dtype=output_dtype).copy(),
                        state=np.frombuffer(state_bytes, dtype=state_dtype)[0].copy())
