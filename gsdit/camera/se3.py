"""Rigid transforms (SE(3)) in the OpenCV camera convention: x right, y down, z forward.

All poses are 4×4 float64 matrices T = [[R, t], [0, 1]]; a camera-to-world pose maps camera coordinates
to world coordinates, X_world = R · X_cam + t, so its translation t is the camera centre.
"""

from __future__ import annotations

import numpy as np

from gsdit.errors import InputError

__all__ = [
    "look_at",
    "rotation_about_axis",
    "rigidity_error",
    "is_rigid",
    "invert_se3",
    "transform_points",
    "interpolate_se3",
    "rotation_angle",
]


def _unit(v: np.ndarray, what: str) -> np.ndarray:
    v = np.asarray(v, dtype=np.float64).reshape(3)
    n = float(np.linalg.norm(v))
    if not np.isfinite(n) or n < 1e-12:
        raise InputError(f"{what} must be a finite non-zero 3-vector, got {v.tolist()}")
    return v / n


def look_at(
    eye: np.ndarray,  # [3]
    target: np.ndarray,  # [3]
    up: np.ndarray = (0.0, -1.0, 0.0),  # [3]
) -> np.ndarray:  # [4, 4] camera-to-world
    """Camera-to-world pose of a camera at ``eye`` whose optical axis (+z) points at ``target``.

    OpenCV axes: z = (target − eye)/|·|, x = z × up (right), y = z × x (down). ``up`` is the world
    direction that should appear up in the image; the default (0, −1, 0) is "up" for a world expressed in
    OpenCV camera coordinates, so ``look_at(0, (0,0,1))`` is the identity.
    """
    eye = np.asarray(eye, dtype=np.float64).reshape(3)
    z = _unit(np.asarray(target, dtype=np.float64).reshape(3) - eye, "look_at: target − eye")
    up = _unit(up, "look_at: up")
    x = np.cross(z, up)
    if np.linalg.norm(x) < 1e-9:
        raise InputError("look_at: the viewing direction is parallel to 'up'; choose another up vector")
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = x, y, z, eye
    return T


def rotation_about_axis(
    axis: np.ndarray,  # [3]
    angle_rad: float,
) -> np.ndarray:  # [3, 3]
    """Rotation by ``angle_rad`` (right-hand rule) about the unit ``axis`` (Rodrigues' formula).

    R = I + sin θ [a]× + (1 − cos θ) [a]×², so R v = v cos θ + (a × v) sin θ + a (a·v)(1 − cos θ).
    """
    a = _unit(axis, "rotation axis")
    A = np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])
    s, c = np.sin(angle_rad), np.cos(angle_rad)
    return np.eye(3) + s * A + (1.0 - c) * (A @ A)


def rigidity_error(T: np.ndarray) -> tuple[float, float, float]:  # T: [..., 4, 4]
    """Worst deviations of ``T`` from a rigid transform.

    Returns (max |RᵀR − I|, max |det R − 1|, max |last row − [0,0,0,1]|); non-finite input gives infinities.
    """
    T = np.asarray(T, dtype=np.float64)
    if not np.all(np.isfinite(T)):
        return float("inf"), float("inf"), float("inf")
    R = T[..., :3, :3]
    orth = np.abs(np.swapaxes(R, -1, -2) @ R - np.eye(3)).max(initial=0.0)
    det = np.abs(np.linalg.det(R) - 1.0).max(initial=0.0)
    row = np.abs(T[..., 3, :] - [0.0, 0.0, 0.0, 1.0]).max(initial=0.0)
    return float(orth), float(det), float(row)


def is_rigid(T: np.ndarray, tol: float = 1e-4) -> bool:  # T: [..., 4, 4]
    """True when every T is finite, its rotation is orthonormal with det +1 and its last row is [0,0,0,1]."""
    T = np.asarray(T)
    if T.ndim < 2 or T.shape[-2:] != (4, 4):
        return False
    return max(rigidity_error(T)) <= tol


def invert_se3(T: np.ndarray) -> np.ndarray:  # [..., 4, 4] -> [..., 4, 4]
    """Inverse of a rigid transform: [[R, t], [0, 1]]⁻¹ = [[Rᵀ, −Rᵀ t], [0, 1]]."""
    T = np.asarray(T, dtype=np.float64)
    Rt = np.swapaxes(T[..., :3, :3], -1, -2)
    out = np.zeros_like(T)
    out[..., :3, :3] = Rt
    out[..., :3, 3] = -(Rt @ T[..., :3, 3:4])[..., 0]
    out[..., 3, 3] = 1.0
    return out


def transform_points(
    T: np.ndarray,  # [..., 4, 4]
    pts: np.ndarray,  # [..., N, 3]
) -> np.ndarray:  # [..., N, 3]
    """Apply T to points: p' = R p + t (batch dimensions of T and pts broadcast)."""
    T = np.asarray(T, dtype=np.float64)
    pts = np.asarray(pts, dtype=np.float64)
    assert pts.shape[-1] == 3, pts.shape
    return np.einsum("...ij,...nj->...ni", T[..., :3, :3], pts) + T[..., None, :3, 3]


def rotation_angle(R: np.ndarray) -> np.ndarray:  # [..., 3, 3] -> [...] radians
    """Angle of a rotation, θ = acos((tr R − 1) / 2), in [0, π]."""
    R = np.asarray(R, dtype=np.float64)
    c = (np.trace(R, axis1=-2, axis2=-1) - 1.0) / 2.0
    return np.arccos(np.clip(c, -1.0, 1.0))


def _so3_log(R: np.ndarray) -> np.ndarray:  # [3, 3] -> [3] axis·angle
    from scipy.spatial.transform import Rotation

    return Rotation.from_matrix(R).as_rotvec()


def interpolate_se3(
    T0: np.ndarray,  # [4, 4]
    T1: np.ndarray,  # [4, 4]
    alpha: float,
) -> np.ndarray:  # [4, 4]
    """Pose between T0 (alpha = 0) and T1 (alpha = 1): geodesic rotation, linear camera centre.

    R(α) = R0 · exp(α · log(R0ᵀ R1)), t(α) = (1 − α) t0 + α t1 (the centre moves on a straight line).
    """
    T0 = np.asarray(T0, dtype=np.float64)
    T1 = np.asarray(T1, dtype=np.float64)
    if alpha == 0.0:
        return T0.copy()
    if alpha == 1.0:
        return T1.copy()
    R0, R1 = T0[:3, :3], T1[:3, :3]
    w = _so3_log(R0.T @ R1)
    angle = float(np.linalg.norm(w))
    dR = np.eye(3) if angle < 1e-15 else rotation_about_axis(w / angle, alpha * angle)
    out = np.eye(4)
    out[:3, :3] = R0 @ dR
    out[:3, 3] = (1.0 - alpha) * T0[:3, 3] + alpha * T1[:3, 3]
    return out
