"""The one reader of the project's TOML inputs (configuration, campaign spec): the text
decoded with named errors, tables whose keys are consumed one by one, numbers range-checked.

Both inputs are validated through these, so a NUL byte, a syntax error, a missing or
misspelt key, an unknown key or a number out of range reads the same in either file, and
names the key.
"""

from __future__ import annotations

import difflib
import math
import tomllib
from typing import Any

from arva_es.errors import ConfigError


def load_toml(text: str, source: str, error: type[ConfigError] = ConfigError) -> dict:
    """The tables of a TOML document, or ``error`` naming ``source`` and what is wrong."""
    if "\0" in text:
        raise error(f"{source}: not a text file (contains NUL bytes)")
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise error(f"{source}: not valid TOML: {exc}") from None
    except RecursionError:
        raise error(f"{source}: not valid TOML: nested too deeply") from None


def describe_range(lo, hi, *, lo_open: bool = False, hi_open: bool = False, unit: str = "") -> str:
    """``[lo, hi] unit`` (``(`` / ``)`` for an open end), as the error messages give it."""
    def show(x):
        return str(x) if isinstance(x, int) and not isinstance(x, bool) else f"{x:g}"
    unit = f" {unit}" if unit else ""
    return f"{'(' if lo_open else '['}{show(lo)}, {show(hi)}{')' if hi_open else ']'}{unit}"


def check_number(path: str, value: Any, lo=None, hi=None, *, want_int: bool = False,
                 lo_open: bool = False, hi_open: bool = False, unit: str = "",
                 error: type[ConfigError] = ConfigError) -> float | int:
    """``value`` as a float (an int if ``want_int``) if it is a finite number in range.

    Raises
    ------
    ConfigError (or ``error``)
        Not a number (booleans are not), not an integer where one is wanted, not finite, or
        outside ``[lo, hi]`` (an end may be open or None).
    """
    allowed = describe_range(lo if lo is not None else -math.inf, hi if hi is not None else math.inf,
                             lo_open=lo_open, hi_open=hi_open, unit=unit)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        kind = "an integer" if want_int else "a number"
        raise error(f"{path}: expected {kind} in {allowed}, got {value!r}")
    if want_int and not isinstance(value, int):
        raise error(f"{path}: expected an integer in {allowed}, got {value!r}")
    if isinstance(value, float) and not math.isfinite(value):
        raise error(f"{path}: value {value!r} is not finite; allowed {allowed}")
    below = lo is not None and (value <= lo if lo_open else value < lo)   # int <-> float exact
    above = hi is not None and (value >= hi if hi_open else value > hi)
    if below or above:
        shown = value if len(str(value)) <= 40 else f"{str(value)[:20]}... ({len(str(value))} digits)"
        raise error(f"{path}: value {shown} is out of range; allowed {allowed}")
    return int(value) if want_int else float(value)


class Table:
    """A TOML table whose keys are consumed one by one; :meth:`finish` refuses the leftovers."""

    def __init__(self, raw, path: str, error: type[ConfigError] = ConfigError):
        if not isinstance(raw, dict):
            raise error(f"{path}: expected a table, got {raw!r}")
        self.raw, self.path, self.error, self.used = raw, path, error, set()

    def key_path(self, key: str) -> str:
        return f"{self.path}.{key}" if self.path else key

    def get(self, key: str, default=None, required: bool = True):
        """The raw value of ``key``; a missing required key names a close misspelling."""
        self.used.add(key)
        if key not in self.raw:
            if required:
                near = difflib.get_close_matches(key, [k for k in self.raw if k not in self.used], n=1)
                hint = f" (is {self.key_path(near[0])!r} a misspelling?)" if near else ""
                raise self.error(f"{self.key_path(key)}: missing{hint}")
            return default
        return self.raw[key]

    def finish(self, allowed=None) -> None:
        """Refuse a key nobody asked for, listing ``allowed`` (default: the keys asked for)."""
        unknown = sorted(set(self.raw) - self.used)
        if unknown:
            names = ", ".join(allowed) if allowed is not None else ", ".join(sorted(self.used))
            raise self.error(f"{self.key_path(unknown[0])}: unknown key; allowed keys are {names}")
