"""What counts as a depth measurement (DESIGN.md: 0 or non-finite means "no measurement")."""

from __future__ import annotations

import numpy as np

__all__ = ["valid_depth"]


def valid_depth(depth):  # [...] NumPy array or torch tensor -> [...] bool of the same kind
    """True where ``depth`` holds a measurement: finite and positive. Works on NumPy arrays and tensors.

    >>> valid_depth(np.array([1.5, 0.0, np.nan, -2.0, np.inf])).tolist()
    [True, False, False, False, False]
    """
    if hasattr(depth, "isfinite"):  # torch.Tensor
        return depth.isfinite() & (depth > 0)
    depth = np.asarray(depth)
    return np.isfinite(depth) & (depth > 0)
