"""The viewer's world: the field at time t as a point cloud, and every camera as a path of poses.

World coordinates: the clip's world for a posed clip (``src_c2w``), else the source camera's own
coordinates (OpenCV axes: x right, y down, z forward), where every relative camera is an offset from the
identity. A point of the field at time t (camera-t coordinates) lies at ``src_c2w[t] · p`` in the world;
a relative camera's frame j at ``src_c2w[s_j] · c2w[j]`` (s_j its source time).

The point cloud holds at most :data:`MAX_POINTS` points (a fixed, seeded subset of the Gaussians, the
same at every time so the cloud does not flicker); the renderer ("look through") always uses them all.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gsdit.camera import Trajectory, invert_se3
from gsdit.field import PseudoGaussianField

__all__ = [
    "MAX_POINTS",
    "PointCloud",
    "point_subset",
    "point_cloud",
    "world_poses",
    "to_source",
    "path_indices",
    "PALETTE",
    "camera_color",
]

MAX_POINTS = 30_000
"""Most points the page is sent for the field at one time (the browser stays fluid)."""

MAX_FRUSTUMS = 12
"""Frustums drawn along one camera path (its line shows every frame)."""

PALETTE = (
    (230, 25, 75),
    (60, 180, 75),
    (0, 130, 200),
    (245, 130, 48),
    (145, 30, 180),
    (70, 240, 240),
    (240, 50, 230),
    (210, 245, 60),
    (0, 128, 128),
    (170, 110, 40),
)


def camera_color(i: int) -> tuple[int, int, int]:
    return PALETTE[i % len(PALETTE)]


@dataclass(frozen=True)
class PointCloud:
    points: np.ndarray  # [M, 3] float32 world coordinates
    colors: np.ndarray  # [M, 3] uint8


def point_subset(num_gaussians: int, cap: int = MAX_POINTS, seed: int = 0) -> np.ndarray:  # [M] int
    """Sorted indices of at most ``cap`` Gaussians (all of them when there are fewer)."""
    if num_gaussians <= cap:
        return np.arange(num_gaussians)
    return np.sort(np.random.default_rng(seed).choice(num_gaussians, size=cap, replace=False))


def point_cloud(
    field: PseudoGaussianField,
    t: int,
    src_c2w: np.ndarray | None = None,
    subset: np.ndarray | None = None,
) -> PointCloud:
    """The field's Gaussians alive at time ``t`` (of ``subset``, default :func:`point_subset`) in the
    world, with their colours."""
    idx = point_subset(field.num_gaussians) if subset is None else subset
    pos = field.positions[t, idx]
    col = field.colors_at(t)[idx]
    if field.alive is not None:
        keep = field.alive[t, idx]
        pos, col = pos[keep], col[keep]
    if src_c2w is not None:
        M = np.asarray(src_c2w[t], dtype=np.float64)
        pos = pos.astype(np.float64) @ M[:3, :3].T + M[:3, 3]
    colors = (np.clip(col, 0, 1) * 255 + 0.5).astype(np.uint8)
    return PointCloud(np.ascontiguousarray(pos, dtype=np.float32), colors)


def world_poses(traj: Trajectory, src_c2w: np.ndarray | None = None) -> np.ndarray:  # [T, 4, 4]
    """The camera of every frame of ``traj`` in the viewer's world (module docstring)."""
    if src_c2w is None:
        return traj.camera_from_source(None) if traj.mode == "relative" else traj.c2w.copy()
    return traj.to_global(src_c2w).c2w


def to_source(c2w_world: np.ndarray, t: float, src_c2w: np.ndarray | None = None) -> np.ndarray:  # [4, 4]
    """A world camera as an offset from the source camera at (integer) time ``t``: what the renderer needs."""
    if src_c2w is None:
        return np.asarray(c2w_world, dtype=np.float64)
    return invert_se3(np.asarray(src_c2w[int(round(t))], dtype=np.float64)) @ c2w_world


def path_indices(num_frames: int, most: int = MAX_FRUSTUMS) -> np.ndarray:  # [<= most] int
    """Frames of a path that get a frustum: evenly spread, the first and last included."""
    if num_frames <= most:
        return np.arange(num_frames)
    return np.unique(np.round(np.linspace(0, num_frames - 1, most)).astype(int))
