"""Plain JSON values from NumPy-laden results (the one helper for every report and description)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = ["jsonable"]


def jsonable(x: Any) -> Any:
    """Dicts, lists, str, int, float, bool and None only; NumPy arrays and scalars become lists and numbers,
    dict keys strings, and non-finite floats ``None`` (JSON has no NaN or infinity).

    >>> jsonable({1: np.arange(3), "x": np.float32(0.5), "bad": float("nan")})
    {'1': [0, 1, 2], 'x': 0.5, 'bad': None}
    """
    if isinstance(x, dict):
        return {str(k): jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return jsonable(x.tolist())
    if isinstance(x, (bool, np.bool_)):
        return bool(x)
    if isinstance(x, (float, np.floating)):
        v = float(x)
        return v if math.isfinite(v) else None
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, np.generic):
        return x.item()
    return x
