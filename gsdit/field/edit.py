"""Object editing: a rigid motion of the Gaussians under a mask, ramped over time.

GS-DiT's object-motion edits (the rotating fan of the paper) move the Gaussians of one object while the
rest of the field stays: at time t the masked Gaussians are rotated about the object's 3D centroid and
translated,

    p'(t) = R(r(t)·θ) (p(t) − c(t)) + c(t) + r(t)·τ,      r(t) ∈ [0, 1] a linear ramp,

with c(t) the centroid of the masked, alive Gaussians at time t, θ the final rotation angle about
``axis`` (camera coordinates) and τ the final translation. The uncovered background stays empty: the
hole is what the video model is asked to fill.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from gsdit.errors import InputError
from gsdit.field.field import PseudoGaussianField

__all__ = ["RigidEdit", "apply_rigid_edit", "parse_axis", "parse_vector"]

_AXES = {"x": (1.0, 0.0, 0.0), "y": (0.0, -1.0, 0.0), "z": (0.0, 0.0, 1.0)}


def parse_vector(text: str, name: str) -> tuple[float, float, float]:
    """'0.1,0,-0.2' → (0.1, 0.0, -0.2); InputError naming ``name`` otherwise."""
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        values = ()
    if len(values) != 3 or not all(np.isfinite(values)):
        raise InputError(f"{name} must be three finite numbers 'x,y,z', got {text!r}")
    return values  # type: ignore[return-value]


def parse_axis(text: str) -> tuple[float, float, float]:
    """'x', 'y' (up, i.e. camera −y), 'z' (the optical axis) or 'ax,ay,az'."""
    if text.lower() in _AXES:
        return _AXES[text.lower()]
    axis = parse_vector(text, "edit axis")
    if np.linalg.norm(axis) == 0:
        raise InputError("edit axis must not be zero")
    return axis


@dataclass
class RigidEdit:
    rotation_deg: float = 0.0
    """Final rotation angle in degrees about ``axis`` through the object's centroid."""
    axis: tuple[float, float, float] = (0.0, -1.0, 0.0)
    """Rotation axis in camera coordinates (default: up, a spin about the vertical)."""
    translation: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Final translation in metres, camera coordinates."""
    start: int = 0
    """First frame of the ramp (before it the object is untouched)."""
    end: int | None = None
    """Last frame of the ramp (after it the motion holds); default: the last frame."""

    def ramp(self, num_frames: int) -> np.ndarray:  # [T] in [0, 1]
        end = num_frames - 1 if self.end is None else self.end
        if not 0 <= self.start <= end < num_frames:
            raise InputError(f"edit ramp frames {self.start}..{end} must lie within 0..{num_frames - 1}")
        t = np.arange(num_frames, dtype=np.float64)
        if end == self.start:
            return (t >= end).astype(np.float64)
        return np.clip((t - self.start) / (end - self.start), 0.0, 1.0)


def apply_rigid_edit(
    field: PseudoGaussianField,
    mask: np.ndarray,  # [N] or [T, N] bool (or [H, W] / [T, H, W] image masks)
    edit: RigidEdit,
) -> PseudoGaussianField:
    """Return a copy of ``field`` with the masked Gaussians moved rigidly (see the module docstring).

    A mask of shape [N] (or [H, W]) selects the same Gaussians at every time, as in track fields; a mask
    of shape [T, N] (or [T, H, W]) selects them per frame, as depth fields need (Gaussian n is pixel n).
    """
    T, N = field.num_frames, field.num_gaussians
    mask = np.asarray(mask).astype(bool)
    H, W = field.image_size
    if mask.shape == (H, W):
        mask = mask.reshape(N)
    elif mask.shape == (T, H, W):
        mask = mask.reshape(T, N)
    if mask.shape == (N,):
        mask = np.broadcast_to(mask, (T, N))
    if mask.shape != (T, N):
        raise InputError(f"edit mask must be [H,W] or [T,H,W] = [{T},{H},{W}], got {mask.shape}")
    axis = np.asarray(edit.axis, dtype=np.float64)
    if not np.all(np.isfinite(axis)) or np.linalg.norm(axis) == 0:
        raise InputError(f"edit axis must be a finite non-zero vector, got {edit.axis}")
    axis = axis / np.linalg.norm(axis)
    tau = np.asarray(edit.translation, dtype=np.float64)
    r = edit.ramp(T)
    alive = field.alive if field.alive is not None else np.ones((T, N), bool)
    positions = field.positions.copy()
    for t in range(T):
        sel = mask[t] & alive[t]
        if not sel.any() or r[t] == 0:
            continue
        p = positions[t, sel].astype(np.float64)
        c = p.mean(axis=0)
        R = Rotation.from_rotvec(axis * np.deg2rad(edit.rotation_deg * r[t])).as_matrix()
        positions[t, sel] = ((p - c) @ R.T + c + r[t] * tau).astype(np.float32)
    return field.with_positions(positions)
