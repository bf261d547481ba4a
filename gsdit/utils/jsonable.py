"""Plain JSON values from NumPy-laden results (the one helper for every report and description)."""

from __future__ import annotations

import math
import os
from typing import Any

import numpy as np

__all__ = ["jsonable", "portable_paths"]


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


def portable_paths(x: Any, root: str | os.PathLike) -> Any:
    """``x`` with every absolute path of this machine in its strings written relative to ``root`` (the
    repository: ``root/a`` → ``a``, ``root/../b`` → ``../b``) and the home folder as ``~``, so that committed
    results name no machine's folders.

    >>> portable_paths({"w": "/work/main/weights/x", "cmd": "run --data /work/data/d"}, "/work/main")
    {'w': 'weights/x', 'cmd': 'run --data ../data/d'}
    """
    root = os.path.abspath(root)
    parent = os.path.dirname(root)
    home = os.path.expanduser("~")
    if isinstance(x, dict):
        return {k: portable_paths(v, root) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [portable_paths(v, root) for v in x]
    if isinstance(x, str):
        x = x.replace(root + os.sep, "").replace(parent + os.sep, ".." + os.sep)
        x = "." if x == root else x
        return x.replace(home + os.sep, "~" + os.sep) if home not in ("/", "") else x
    return x
