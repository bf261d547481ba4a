"""Scale policy: turn the output of a relative depth model into metric-looking depth for a whole clip.

Relative models (Depth Anything V2 ``*-hf``, MiDaS-style DPT) predict *affine-invariant disparity*: inverse
depth up to an unknown scale and shift. The pipeline needs depth in metres (DESIGN.md). With no metric cue
we pick one affine map for the **whole clip** — never per frame, which would make the scene breathe in and
out over time and break the temporal consistency the tracker and the Gaussian field rely on:

1. **Shift** the disparity so its clip-wide minimum becomes slightly positive:
   ``d' = d − min(d) + (max(d) − min(d)) / (R − 1)`` with ``R = max_depth_ratio`` (default 100). After
   inversion the farthest point of the clip (sky, background) is exactly ``R`` times farther than the
   nearest one, so the background stays finite instead of going to infinity.
2. **Invert**: ``z = 1 / d'``.
3. **Scale** the whole clip so that the median depth of frame 0 equals ``median_depth`` metres (default 2 m).
   The paper's evaluation trajectory (``arcball``) orbits the camera about the pivot (0, 0, 2) in
   source-camera coordinates; with the scene's median depth at 2 m the pivot lies in the middle of the
   scene, so the orbit looks *at* the content for every clip whatever the model's unknown scale.

Models that predict affine-invariant *depth* (``kind="relative-depth"``) get steps 1 and 3 without the
inversion. Metric models are passed through. In every case non-finite or negative values become 0 (no
measurement).

:func:`align_scale` fits the single scale factor to sparse metric measurements (e.g. LiDAR, SfM points)
by least squares, for users who have them.
"""

from __future__ import annotations

import numpy as np

from gsdit.core.depth import valid_depth
from gsdit.errors import InputError

__all__ = [
    "DEPTH_KINDS",
    "DEFAULT_MEDIAN_DEPTH",
    "DEFAULT_MAX_DEPTH_RATIO",
    "clean_depth",
    "disparity_to_depth",
    "relative_depth_to_depth",
    "to_metric",
    "align_scale",
]

DEPTH_KINDS = ("metric", "relative-disparity", "relative-depth")
DEFAULT_MEDIAN_DEPTH = 2.0  # metres: the arcball pivot (0, 0, 2) of the paper's protocol
DEFAULT_MAX_DEPTH_RATIO = 100.0  # farthest / nearest depth of a clip after the disparity shift


def clean_depth(depth: np.ndarray) -> np.ndarray:
    """float32 copy with non-finite and negative values set to 0 (no measurement)."""
    d = np.array(depth, dtype=np.float32, copy=True)
    d[~np.isfinite(d) | (d < 0)] = 0.0
    return d


def _shift_positive(x: np.ndarray, valid: np.ndarray, max_ratio: float) -> np.ndarray:
    """x − min + (max − min)/(R − 1) on valid pixels (step 1); the clip-wide max/min ratio is then R."""
    if max_ratio <= 1:
        raise InputError(f"max_depth_ratio must be > 1, got {max_ratio}")
    lo, hi = float(x[valid].min()), float(x[valid].max())
    rng = hi - lo
    if rng <= 1e-12 * max(abs(hi), 1.0):
        return np.ones_like(x)  # a constant prediction carries no structure: a fronto-parallel plane
    return x - lo + rng / (max_ratio - 1.0)


def _scale_to_median(z: np.ndarray, valid: np.ndarray, median_depth: float, ref_frame: int) -> np.ndarray:
    """Scale the whole clip so the median valid depth of ``ref_frame`` is ``median_depth`` (step 3)."""
    if not (np.isfinite(median_depth) and median_depth > 0):
        raise InputError(f"median_depth must be positive, got {median_depth}")
    ref = valid[ref_frame]
    if not ref.any():
        ref_vals = z[valid]  # frame 0 has no valid pixel: fall back to the whole clip
    else:
        ref_vals = z[ref_frame][ref]
    return z * (median_depth / float(np.median(ref_vals)))


def _finite_or_zero(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:  # float64 values, [T, H, W] bool
    """A model output in float64 with non-finite values set to 0, and where it was finite."""
    d = np.asarray(x, dtype=np.float64)
    valid = np.isfinite(d)
    if not valid.any():
        raise InputError("depth model produced no finite value")
    return np.where(valid, d, 0.0), valid


def disparity_to_depth(
    disparity: np.ndarray,  # [T, H, W] affine-invariant disparity of one clip
    median_depth: float = DEFAULT_MEDIAN_DEPTH,
    max_depth_ratio: float = DEFAULT_MAX_DEPTH_RATIO,
    ref_frame: int = 0,
) -> np.ndarray:  # [T, H, W] float32 metres
    """Shift, invert and scale relative disparity with one affine map per clip (module docstring)."""
    d, valid = _finite_or_zero(disparity)
    shifted = _shift_positive(d, valid, max_depth_ratio)
    z = np.zeros_like(shifted)
    z[valid] = 1.0 / shifted[valid]
    z = _scale_to_median(z, valid, median_depth, ref_frame)
    z[~valid] = 0.0
    return z.astype(np.float32)


def relative_depth_to_depth(
    depth: np.ndarray,  # [T, H, W] affine-invariant depth of one clip
    median_depth: float = DEFAULT_MEDIAN_DEPTH,
    max_depth_ratio: float = DEFAULT_MAX_DEPTH_RATIO,
    ref_frame: int = 0,
) -> np.ndarray:  # [T, H, W] float32 metres
    """Shift and scale affine-invariant depth with one affine map per clip (steps 1 and 3)."""
    d, valid = _finite_or_zero(depth)
    z = _scale_to_median(_shift_positive(d, valid, max_depth_ratio), valid, median_depth, ref_frame)
    z[~valid] = 0.0
    return z.astype(np.float32)


def to_metric(
    raw: np.ndarray,  # [T, H, W] model output
    kind: str,
    median_depth: float = DEFAULT_MEDIAN_DEPTH,
    max_depth_ratio: float = DEFAULT_MAX_DEPTH_RATIO,
) -> np.ndarray:  # [T, H, W] float32 metres
    """Apply the scale policy for a model output of the given ``kind`` (one of :data:`DEPTH_KINDS`)."""
    if kind == "metric":
        return clean_depth(raw)
    if kind == "relative-disparity":
        return disparity_to_depth(raw, median_depth, max_depth_ratio)
    if kind == "relative-depth":
        return relative_depth_to_depth(raw, median_depth, max_depth_ratio)
    raise InputError(f"depth kind must be one of {', '.join(DEPTH_KINDS)}, got {kind!r}")


def align_scale(
    depth: np.ndarray,  # [T, H, W] or [H, W] depth up to scale
    reference: np.ndarray,  # same shape, metric; 0/non-finite where unmeasured (may be sparse)
    mask: np.ndarray | None = None,  # same shape, bool: pixels allowed in the fit
) -> tuple[np.ndarray, float]:
    """Least-squares scale ``s = argmin Σ (s·z − z_ref)² = Σ z·z_ref / Σ z²`` over pixels valid in both.

    Returns the rescaled depth (float32, invalid pixels kept at 0) and ``s``.
    """
    z = np.asarray(depth, dtype=np.float64)
    r = np.asarray(reference, dtype=np.float64)
    if z.shape != r.shape:
        raise InputError(f"reference depth has shape {r.shape}, the depth is {z.shape}")
    valid = valid_depth(z) & valid_depth(r)
    if mask is not None:
        valid &= np.asarray(mask, dtype=bool)
    if valid.sum() < 1:
        raise InputError("reference depth has no valid pixel in common with the depth")
    s = float(np.sum(z[valid] * r[valid]) / np.sum(z[valid] ** 2))
    return clean_depth(z * s), s
