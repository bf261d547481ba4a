"""Pinhole intrinsics: construction from a field of view, resize/crop bookkeeping, file loading.

Convention (DESIGN.md): K = [[fx, s, cx], [0, fy, cy], [0, 0, 1]] in continuous pixel coordinates, where
(0, 0) is the top-left image corner and the centre of pixel (row i, column j) is (j + 0.5, i + 0.5).
A centred principal point is therefore exactly (W/2, H/2), and resizing an image by a factor s maps every
continuous coordinate x to s·x, so cx' = s·cx with no half-pixel correction.
"""

from __future__ import annotations

import math

import numpy as np

from gsdit.errors import InputError
from gsdit.io.intrinsics import DEFAULT_FOV_DEG, K_from_fov, check_image_size, default_K, load_K, validate_K

__all__ = [
    "DEFAULT_FOV_DEG",
    "K_from_fov",
    "default_K",
    "scale_K",
    "crop_K",
    "load_K",
    "validate_K",
    "fov_from_K",
    "pixel_grid",
    "unproject",
]


def fov_from_K(K: np.ndarray, width: int, height: int) -> tuple[float, float]:
    """Horizontal and vertical field of view in degrees of a centred camera (2·atan(W / 2fx), ...)."""
    K = validate_K(K)
    w, h = check_image_size(width, height)
    return (
        math.degrees(2.0 * math.atan(0.5 * w / K[0, 0])),
        math.degrees(2.0 * math.atan(0.5 * h / K[1, 1])),
    )


def scale_K(
    K: np.ndarray,  # [..., 3, 3]
    sx: float,
    sy: float | None = None,
) -> np.ndarray:  # [..., 3, 3]
    """Intrinsics after resizing the image by (sx, sy): continuous x → sx·x, y → sy·y.

    K' = diag(sx, sy, 1) · K, so fx' = sx·fx, cx' = sx·cx exactly (e.g. 640 → 320 halves cx = 320 to 160).
    ``sy`` defaults to ``sx``.
    """
    sy = sx if sy is None else sy
    if not (math.isfinite(sx) and math.isfinite(sy)) or sx <= 0 or sy <= 0:
        raise InputError(f"resize factors must be finite and positive, got sx={sx}, sy={sy}")
    K = np.asarray(K, dtype=np.float64)
    S = np.diag([float(sx), float(sy), 1.0])
    return S @ K


def crop_K(
    K: np.ndarray,  # [..., 3, 3]
    x0: float,
    y0: float,
) -> np.ndarray:  # [..., 3, 3]
    """Intrinsics after cropping the image so that continuous point (x0, y0) becomes the new origin.

    Only the principal point moves: cx' = cx − x0, cy' = cy − y0.
    """
    if not (math.isfinite(x0) and math.isfinite(y0)):
        raise InputError(f"crop offset must be finite, got ({x0}, {y0})")
    K = np.array(K, dtype=np.float64, copy=True)
    K[..., 0, 2] -= float(x0)
    K[..., 1, 2] -= float(y0)
    return K


def pixel_grid(height: int, width: int, dtype=np.float64) -> np.ndarray:  # [H, W, 2]
    """Continuous coordinates (x, y) = (j + 0.5, i + 0.5) of every pixel centre (DESIGN.md)."""
    ys, xs = np.meshgrid(np.arange(height) + 0.5, np.arange(width) + 0.5, indexing="ij")
    return np.stack([xs, ys], axis=-1).astype(dtype)


def unproject(
    xy: np.ndarray,  # [..., 2] continuous image coordinates
    depth: np.ndarray,  # [...] z in metres
    K: np.ndarray,  # [3, 3]
) -> np.ndarray:  # [..., 3] camera coordinates
    """X = z · K⁻¹ [x, y, 1]ᵀ (K without skew)."""
    x = (xy[..., 0] - K[0, 2]) / K[0, 0] * depth
    y = (xy[..., 1] - K[1, 2]) / K[1, 1] * depth
    return np.stack([x, y, depth], axis=-1)


def project(
    points: np.ndarray,  # [..., 3] camera coordinates
    K: np.ndarray,  # [3, 3]
    near: float = 1e-6,
) -> tuple[np.ndarray, np.ndarray]:  # xy [..., 2] continuous image coordinates, in_front [...] bool
    """The inverse of :func:`unproject`: x = fx·X/z + cx, y = fy·Y/z + cy for points with z > ``near``
    (``in_front``); points behind get finite placeholder coordinates (those of z = 1) to be masked out."""
    z = points[..., 2]
    in_front = z > near
    zs = np.where(in_front, z, 1.0)
    x = K[0, 0] * points[..., 0] / zs + K[0, 2]
    y = K[1, 1] * points[..., 1] / zs + K[1, 2]
    return np.stack([x, y], axis=-1), in_front
