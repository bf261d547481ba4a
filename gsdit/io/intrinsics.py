"""Camera intrinsics as inputs: the default, a field of view, and intrinsics files (checked).

The floor below :mod:`gsdit.camera` (which re-exports these and adds resize/crop bookkeeping and
projection): :func:`gsdit.io.load_clip` needs them, and io must not depend on camera.

Convention (DESIGN.md): K = [[fx, s, cx], [0, fy, cy], [0, 0, 1]] in continuous pixel coordinates, where
(0, 0) is the top-left image corner and the centre of pixel (row i, column j) is (j + 0.5, i + 0.5); a
centred principal point is exactly (W/2, H/2).
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import numpy as np

from gsdit.errors import InputError

__all__ = ["DEFAULT_FOV_DEG", "check_image_size", "K_from_fov", "default_K", "validate_K", "load_K"]


DEFAULT_FOV_DEG = 60.0
"""Horizontal field of view assumed when the user gives no intrinsics (a typical phone/cinema clip)."""


def check_image_size(width: int, height: int) -> tuple[int, int]:
    """``(width, height)`` as positive ints (InputError otherwise)."""
    if isinstance(width, bool) or isinstance(height, bool):
        raise InputError(f"image size must be positive integers, got {width}x{height}")
    try:
        w, h = int(width), int(height)
    except (TypeError, ValueError):
        raise InputError(f"image size must be positive integers, got {width!r}x{height!r}") from None
    if w != width or h != height or w <= 0 or h <= 0:
        raise InputError(f"image size must be positive integers, got {width}x{height}")
    return w, h


def K_from_fov(
    width: int,
    height: int,
    fov_deg: float,
    axis: str = "horizontal",
) -> np.ndarray:  # [3, 3] float64
    """Intrinsics of a pinhole camera with square pixels (fx = fy) and a centred principal point.

    ``fov_deg`` is the full opening angle across the image ``axis``: ``"horizontal"`` (the width),
    ``"vertical"`` (the height) or ``"diagonal"``. With extent L pixels along that axis,
    f = (L / 2) / tan(fov / 2); the principal point is (W/2, H/2).
    """
    w, h = check_image_size(width, height)
    fov = float(fov_deg)
    if not math.isfinite(fov) or not 0.0 < fov < 180.0:
        raise InputError(f"field of view must be in (0, 180) degrees, got {fov_deg}")
    extents = {"horizontal": w, "vertical": h, "diagonal": math.hypot(w, h)}
    if axis not in extents:
        raise InputError(f"fov axis must be one of {', '.join(extents)}, got {axis!r}")
    f = 0.5 * extents[axis] / math.tan(math.radians(fov) / 2.0)
    return np.array([[f, 0.0, w / 2.0], [0.0, f, h / 2.0], [0.0, 0.0, 1.0]], dtype=np.float64)


def default_K(width: int, height: int) -> np.ndarray:  # [3, 3] float64
    """The documented default when the user gives no intrinsics: a horizontal field of view of 60°.

    60° (``DEFAULT_FOV_DEG``) matches a typical phone main camera or a 35 mm-equivalent cinema lens of
    about 31 mm; square pixels, principal point at the image centre (W/2, H/2).
    """
    return K_from_fov(width, height, DEFAULT_FOV_DEG, axis="horizontal")


def validate_K(
    K: np.ndarray,  # [..., 3, 3]
    where: str = "K",
    width: int | None = None,
    height: int | None = None,
) -> np.ndarray:  # [..., 3, 3] float64
    """Check a (batch of) pinhole intrinsics and return it as float64; raise InputError otherwise.

    Requires a finite [..., 3, 3] array with positive focal lengths fx = K[0,0], fy = K[1,1], K[1,0] = 0
    and last row [0, 0, 1] (the skew K[0,1] may be non-zero). With ``width`` and ``height`` the principal
    point must lie inside the image [0, W] × [0, H] (a K for another resolution is the usual mistake).
    ``where`` names the matrix in messages (a file, a frame).
    """
    try:
        K = np.asarray(K, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"{where} must be a 3x3 matrix of numbers") from None
    if K.ndim < 2 or K.shape[-2:] != (3, 3):
        raise InputError(f"{where} must be a 3x3 matrix, got shape {K.shape}")
    if not np.all(np.isfinite(K)):
        raise InputError(f"{where} has non-finite values (NaN or inf)")
    if np.any(K[..., 0, 0] <= 0) or np.any(K[..., 1, 1] <= 0):
        raise InputError(
            f"{where} must have positive focal lengths, "
            f"got fx={K[..., 0, 0].min():g}, fy={K[..., 1, 1].min():g}"
        )
    if np.any(np.abs(K[..., 2, :] - [0.0, 0.0, 1.0]) > 1e-9) or np.any(np.abs(K[..., 1, 0]) > 1e-9):
        raise InputError(f"{where} must be [[fx,s,cx],[0,fy,cy],[0,0,1]]")
    if width is not None and height is not None:
        w, h = check_image_size(width, height)
        cx, cy = K[..., 0, 2], K[..., 1, 2]
        if np.any(cx < 0) or np.any(cx > w) or np.any(cy < 0) or np.any(cy > h):
            raise InputError(
                f"{where} principal point ({float(np.ravel(cx)[0]):g}, {float(np.ravel(cy)[0]):g}) lies "
                f"outside the {w}x{h} image; intrinsics for another resolution? (rescale with scale_K)"
            )
    return K


def _K_from_json(data: object, where: str, width: int | None, height: int | None) -> np.ndarray:
    if not isinstance(data, dict):
        raise InputError(f"{where} must hold a JSON object with 'K' or fx/fy/cx/cy")
    if "K" in data:
        return np.asarray(data["K"], dtype=np.float64)
    if "fx" not in data:
        raise InputError(f"{where} has neither 'K' nor 'fx' (expected 'K': 3x3 or fx, fy, cx, cy)")
    values = {}
    for key in ("fx", "fy", "cx", "cy"):
        v = data.get(key)
        if v is None:
            continue
        if isinstance(v, bool) or not isinstance(v, int | float):
            raise InputError(f"{where}: '{key}' must be a number, got {v!r}")
        values[key] = float(v)
    fx = values["fx"]
    fy = values.get("fy", fx)  # square pixels unless stated
    if "cx" not in values or "cy" not in values:
        if width is None or height is None:
            raise InputError(
                f"{where} lacks cx/cy (give them, or the image size for a centred principal point)"
            )
    cx = values.get("cx", (width or 0) / 2.0)
    cy = values.get("cy", (height or 0) / 2.0)
    return np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])


def load_K(
    path: str | os.PathLike,
    width: int | None = None,
    height: int | None = None,
) -> np.ndarray:  # [3, 3] float64
    """Read pinhole intrinsics from a file.

    Formats, by suffix:
    - ``.json``: an object with ``"K"`` (3x3 nested list) or ``"fx"``, ``"cx"``, ``"cy"`` (``"fy"``
      defaults to fx; cx/cy default to W/2, H/2 when ``width``/``height`` are given);
    - ``.npy``: a 3x3 array; ``.npz``: an archive with a 3x3 array ``K``;
    - anything else: a text matrix of 3 rows of 3 numbers (like 7-Scenes' ``camera-intrinsics.txt``).
    The result is checked with :func:`validate_K` (with the image size when given).
    """
    path = Path(path)
    where = str(path)
    if not path.is_file():
        raise InputError(f"intrinsics file {where} not found")
    suffix = path.suffix.lower()
    try:
        if suffix == ".json":
            try:
                data = json.loads(path.read_text())
            except json.JSONDecodeError as e:
                raise InputError(f"{where} is not valid JSON (line {e.lineno}: {e.msg})") from None
            K = _K_from_json(data, where, width, height)
        elif suffix == ".npy":
            K = np.load(path, allow_pickle=False)
        elif suffix == ".npz":
            with np.load(path, allow_pickle=False) as z:
                if "K" not in z.files:
                    raise InputError(f"{where} has no array 'K' (found: {', '.join(z.files) or 'nothing'})")
                K = z["K"]
        else:
            K = np.loadtxt(path, dtype=np.float64, ndmin=2)
    except InputError:
        raise
    except (ValueError, OSError, UnicodeDecodeError) as e:
        msg = str(e).splitlines()[0] if str(e) else type(e).__name__
        raise InputError(f"cannot read intrinsics from {where}: {msg}") from None
    return validate_K(np.asarray(K, dtype=np.float64), where=where, width=width, height=height)
