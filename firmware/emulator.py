"""In-process Cortex-M4F emulation of a linked image with unicorn: call a C function, count
its instructions.

The ELF's loadable segments are mapped as the startup code would leave them (``.data`` at
its run address, ``.bss`` zero), the CPU model is a Cortex-M4 (Thumb-2, single-precision
VFP; double-precision VFP instructions are rejected, as on the chip), and each call returns
to a trap address outside the image.  Instruction counts come from the translation-block
hook: every block executed adds the number of Thumb instructions it holds (cached per
block), which equals a per-instruction count at a fraction of the cost
(``exact_counts=True`` uses the per-instruction hook, to check that claim).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from elftools.elf.elffile import ELFFile
from elftools.elf.sections import SymbolTableSection
from unicorn import (UC_ARCH_ARM, UC_HOOK_BLOCK, UC_HOOK_CODE, UC_MODE_MCLASS, UC_MODE_THUMB,
                     UC_PROT_ALL, Uc, UcError)
from unicorn.arm_const import (UC_ARM_REG_LR, UC_ARM_REG_PC, UC_ARM_REG_R0, UC_ARM_REG_R1,
                               UC_ARM_REG_R2, UC_ARM_REG_R3, UC_ARM_REG_SP,
                               UC_CPU_ARM_CORTEX_M4)

#: Memory of the STM32F405 (netduinoplus2), as in firmware/target/stm32f405.ld.
FLASH_BASE, FLASH_SIZE = 0x08000000, 1024 * 1024
SRAM_BASE, SRAM_SIZE = 0x20000000, 128 * 1024
#: A page outside flash and SRAM holding the return trap of every call.
TRAP_BASE, TRAP_SIZE = 0x1FFF0000, 0x1000
#: Bound on the instructions of one call: a runaway loop is an error, not a hang.
MAX_INSTRUCTIONS_PER_CALL = 5_000_000

_ARG_REGS = (UC_ARM_REG_R0, UC_ARM_REG_R1, UC_ARM_REG_R2, UC_ARM_REG_R3)


class EmulationError(RuntimeError):
    """The emulated code faulted, ran away, or the image lacks what the caller needs."""


@dataclass(frozen=True)
class Symbol:
    name: str
    address: int
    size: int


def thumb_instruction_count(code: bytes) -> int:
    """Number of Thumb-2 instructions in a run of code (16-bit unless the first halfword's
    top five bits are 0b11101, 0b11110 or 0b11111)."""
    n, i = 0, 0
    while i + 1 < len(code):
        hw = code[i] | (code[i + 1] << 8)
        i += 4 if (hw >> 11) in (0b11101, 0b11110, 0b11111) else 2
        n += 1
    return n


def read_symbols(elf_path: Path) -> dict[str, Symbol]:
    """Function and object symbols of an ELF (name -> address without the Thumb bit, size)."""
    with open(elf_path, "rb") as fh:
        elf = ELFFile(fh)
        table = elf.get_section_by_name(".symtab")
        if not isinstance(table, SymbolTableSection):
            raise EmulationError(f"{elf_path}: no symbol table (stripped image?)")
        out = {}
        for sym in table.iter_symbols():
            if sym["st_info"]["type"] in ("STT_FUNC", "STT_OBJECT") and sym.name:
                out[sym.name] = Symbol(sym.name, sym["st_value"] & ~1, sym["st_size"])
        return out


class CortexM4Emulator:
    """One Cortex-M4F running one image; functions are called with integer (pointer) args.

    Parameters
    ----------
    elf_path : path
        A linked image for :data:`FLASH_BASE` / :data:`SRAM_BASE` (firmware/build.py).
    count_instructions : bool
        Count the instructions of every call (``last_instructions``); costs some speed.
    exact_counts : bool
        Count with the per-instruction hook instead of the per-block one (slow; tests).
    """

    def __init__(self, elf_path: Path, count_instructions: bool = False,
                 exact_counts: bool = False):
        self.elf_path = Path(elf_path)
        self.symbols = read_symbols(self.elf_path)
        self._estack = SRAM_BASE + SRAM_SIZE
        self.uc = Uc(UC_ARCH_ARM, UC_MODE_THUMB | UC_MODE_MCLASS)
        self.uc.ctl_set_cpu_model(UC_CPU_ARM_CORTEX_M4)
        for base, size in ((FLASH_BASE, FLASH_SIZE), (SRAM_BASE, SRAM_SIZE),
                           (TRAP_BASE, TRAP_SIZE)):
            self.uc.mem_map(base, size, UC_PROT_ALL)
        self.uc.mem_write(TRAP_BASE, b"\x00\xbe" * (TRAP_SIZE // 2))   # bkpt #0, never run
        self._load_segments()
        self.last_instructions = 0
        self._block_counts: dict[tuple[int, int], int] = {}
        if count_instructions or exact_counts:
            if exact_counts:
                self.uc.hook_add(UC_HOOK_CODE, self._on_instruction)
            else:
                self.uc.hook_add(UC_HOOK_BLOCK, self._on_block)
            self.uc.ctl_flush_tb()

    def _load_segments(self) -> None:
        with open(self.elf_path, "rb") as fh:
            elf = ELFFile(fh)
            if elf["e_machine"] != "EM_ARM":
                raise EmulationError(f"{self.elf_path}: not an ARM image")
            for seg in elf.iter_segments():
                if seg["p_type"] != "PT_LOAD" or seg["p_filesz"] == 0:
                    continue
                data = seg.data()
                # Load image (flash) and run address (what the startup copy of .data makes).
                for addr in {seg["p_paddr"], seg["p_vaddr"]}:
                    self._check_range(addr, len(data))
                    self.uc.mem_write(addr, data)

    def _check_range(self, addr: int, size: int) -> None:
        for base, length in ((FLASH_BASE, FLASH_SIZE), (SRAM_BASE, SRAM_SIZE)):
            if base <= addr and addr + size <= base + length:
                return
        raise EmulationError(f"{self.elf_path}: segment at {addr:#x}+{size} outside flash/SRAM")

    def _on_block(self, uc, address, size, _user):
        key = (address, size)
        n = self._block_counts.get(key)
        if n is None:
            n = self._block_counts[key] = thumb_instruction_count(bytes(uc.mem_read(address, size)))
        self.last_instructions += n

    def _on_instruction(self, uc, address, size, _user):
        self.last_instructions += 1

    def symbol(self, name: str) -> Symbol:
        """Address and size of a global symbol of the image."""
        try:
            return self.symbols[name]
        except KeyError:
            raise EmulationError(f"{self.elf_path}: no symbol {name!r}") from None

    def write(self, address: int, data: bytes) -> None:
        self.uc.mem_write(address, bytes(data))

    def read(self, address: int, size: int) -> bytes:
        return bytes(self.uc.mem_read(address, size))

    def call(self, function: str, *args: int) -> int:
        """Run ``function(args...)`` to its return; returns r0 (as uint32).

        Raises
        ------
        EmulationError
            On a fault, an instruction the CPU model rejects, or a call that does not return
            within :data:`MAX_INSTRUCTIONS_PER_CALL` instructions.
        """
        if len(args) > len(_ARG_REGS):
            raise ValueError("at most four register arguments")
        entry = self.symbol(function).address
        uc = self.uc
        for reg, value in zip(_ARG_REGS, args):
            uc.reg_write(reg, value & 0xFFFFFFFF)
        uc.reg_write(UC_ARM_REG_SP, self._estack)
        uc.reg_write(UC_ARM_REG_LR, TRAP_BASE | 1)
        self.last_instructions = 0
        try:
            uc.emu_start(entry | 1, TRAP_BASE, count=MAX_INSTRUCTIONS_PER_CALL)
        except UcError as exc:
            pc = uc.reg_read(UC_ARM_REG_PC)
            raise EmulationError(f"{function}: {exc} at pc={pc:#010x} ({self.where(pc)})") from exc
        pc = uc.reg_read(UC_ARM_REG_PC)
        if pc != TRAP_BASE:
            raise EmulationError(f"{function} did not return within "
                                 f"{MAX_INSTRUCTIONS_PER_CALL} instructions (pc={pc:#010x})")
        return uc.reg_read(UC_ARM_REG_R0)

    def where(self, pc: int) -> str:
        """Name of the function holding an address (for error messages)."""
        for sym in self.symbols.values():
            if sym.address <= pc < sym.address + max(sym.size, 1):
                return f"{sym.name}+{pc - sym.address:#x}"
        return "outside the image"
