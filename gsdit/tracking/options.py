"""Range checks of numeric options (training and network configs): one InputError naming the option."""

from __future__ import annotations

import math
from typing import Any

from gsdit.errors import InputError

__all__ = ["check_number"]


def check_number(
    what: str,  # e.g. "tracker training option", "D3D-PT config"
    name: str,
    value: Any,
    integer: bool,
    lo: float,
    hi: float | None = None,
    lo_open: bool = False,  # value must be > lo rather than >= lo
) -> int | float:
    """``value`` as an int (``integer``) or float when finite and within the bounds, else InputError."""
    ok = isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)
    ok = ok and (not integer or float(value).is_integer())
    ok = ok and (value > lo if lo_open else value >= lo) and (hi is None or value <= hi)
    if not ok:
        bound = f"{'>' if lo_open else '>='} {lo:g}" + ("" if hi is None else f" and <= {hi:g}")
        kind = "an integer" if integer else "a finite number"
        raise InputError(f"{what} {name} must be {kind} {bound}, got {value!r}")
    return int(value) if integer else float(value)
