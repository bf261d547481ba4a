"""Small helpers shared by the readers of ReCamMaster, TrajectoryCrafter/ViewCrafter, NeoVerse and DaS paths.

Elementary 4×4 transforms (right-handed rotations about the coordinate axes, translations), a JSON loader
with one-line errors, number checks that name their key, and the rule that fits a path to the clip length.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from gsdit.camera.formats.base import HEAD_BYTES, read_text
from gsdit.camera.trajectory import Trajectory
from gsdit.errors import InputError

__all__ = ["rot4", "trans4", "load_json", "finite", "fit_length", "fits_head", "MAX_JSON_BYTES"]

MAX_JSON_BYTES = 64 * 1024 * 1024
"""Larger JSON files are refused before parsing (no camera path of 100k frames is that big)."""


def rot4(axis: str, deg: float) -> np.ndarray:  # [4, 4]
    """Rotation by ``deg`` degrees about the x, y or z axis (right-hand rule), as a 4×4 transform.

    Rx = [[1,0,0],[0,c,−s],[0,s,c]], Ry = [[c,0,s],[0,1,0],[−s,0,c]], Rz = [[c,−s,0],[s,c,0],[0,0,1]].
    """
    a = math.radians(deg)
    c, s = math.cos(a), math.sin(a)
    i, j = {"x": (1, 2), "y": (2, 0), "z": (0, 1)}[axis]
    T = np.eye(4)
    T[i, i], T[i, j], T[j, i], T[j, j] = c, -s, s, c
    return T


def trans4(x: float, y: float, z: float) -> np.ndarray:  # [4, 4]
    """Translation by (x, y, z) as a 4×4 transform."""
    T = np.eye(4)
    T[:3, 3] = (x, y, z)
    return T


def load_json(path: Path) -> object:
    """The parsed JSON of ``path``; one-line errors (with the line number) for bad or huge files."""
    path = Path(path)
    try:
        size = path.stat().st_size
    except FileNotFoundError:
        raise InputError(f"trajectory file not found: {path}") from None
    if size > MAX_JSON_BYTES:
        raise InputError(f"{path}: {size} bytes is too large for a camera-path JSON")
    try:
        return json.loads(read_text(path))
    except json.JSONDecodeError as e:
        raise InputError(f"{path} is not valid JSON (line {e.lineno}: {e.msg})") from None


def finite(value: object, where: str, positive: bool = False) -> float:
    """``value`` as a float if it is a finite JSON number (and > 0 when ``positive``), else one line."""
    ok = isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)
    if not ok or (positive and value <= 0):
        kind = "a finite positive number" if positive else "a finite number"
        raise InputError(f"{where} must be {kind}, got {value!r}")
    return float(value)


def fit_length(traj: Trajectory, num_frames: int | None) -> Trajectory:
    """``traj`` resampled (geodesically, :meth:`Trajectory.resample`) to ``num_frames`` when that is given."""
    if num_frames is None or num_frames == len(traj):
        return traj
    return traj.resample(num_frames)


def fits_head(path: Path) -> bool:
    """True when the whole file is within the bytes a detector sees (small text formats)."""
    try:
        return Path(path).stat().st_size <= HEAD_BYTES
    except OSError:
        return False
