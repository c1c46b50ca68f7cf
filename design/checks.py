"""One pass/fail design check: what the design computation and its analyses return."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Check:
    """One pass/fail design check with the numbers behind it."""

    name: str
    ok: bool
    detail: str

    def __post_init__(self):
        object.__setattr__(self, "ok", bool(self.ok))
