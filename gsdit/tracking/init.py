"""D3D-PT initialisation: sparse 2D tracks on a grid, interpolated to every pixel (GS-DiT §3.1, after DOT).

Sparse source (weight-free, the default): OpenCV's pyramidal Lucas–Kanade (``cv2.calcOpticalFlowPyrLK``)
on a regular grid of query-frame pixels, chained frame to frame away from the query frame q in both
directions. A track survives a step when LK converges, the step passes a forward–backward check (tracking
the new position back lands within ``fb_threshold`` px of the old one) and the point stays inside the
frame; a failed track stays lost (LK cannot re-find a point after an occlusion — the refinement's
all-pairs correlation can).

Dense interpolation (DOT's nearest-track rule): in target frame t, each query-frame pixel takes the motion
of the nearest (in the query frame) grid track still alive at t, ``x_t = x_q + (p_t^k − p_q^k)``. With no
live track the pixel stays where it is. Initial depth is the query frame's depth at the pixel,
d_t = D_q(x_q), and initial visibility v_t = 1 (the network refines all three).

Optional sparse source: CoTracker3 from a local checkpoint (:mod:`gsdit.tracking.cotracker`,
``D3DPTPredictor(init="cotracker3", init_weights=...)``), on the same grid.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from scipy.ndimage import distance_transform_edt

from gsdit.camera.intrinsics import pixel_grid

__all__ = ["SparseGridTracks", "grid_points", "lk_grid_tracks", "nearest_dense", "dense_init"]


@dataclass
class SparseGridTracks:
    """Grid tracks from a query frame: positions in every frame and whether each is still tracked."""

    query_xy: np.ndarray  # [N, 2] grid positions in the query frame (pixel centres)
    xy: np.ndarray  # [T, N, 2] positions in every frame (last tracked position once lost)
    alive: np.ndarray  # [T, N] bool
    query_frame: int


def _grey(frame: np.ndarray) -> np.ndarray:
    return cv2.cvtColor(np.ascontiguousarray(frame), cv2.COLOR_RGB2GRAY)


def grid_points(H: int, W: int, stride: int) -> np.ndarray:  # [N, 2] float32, row-major
    """Pixel centres of every ``stride``-th pixel from ``stride // 2``: the sparse sources' query grid."""
    ys = np.arange(stride // 2, H, stride)
    xs = np.arange(stride // 2, W, stride)
    gx, gy = np.meshgrid(xs + 0.5, ys + 0.5)
    return np.stack([gx.ravel(), gy.ravel()], axis=-1).astype(np.float32)


def lk_grid_tracks(
    frames: np.ndarray,  # [T, H, W, 3] uint8
    query_frame: int = 0,
    stride: int = 4,
    window: int = 15,
    levels: int = 3,
    fb_threshold: float = 1.0,  # px
) -> SparseGridTracks:
    """Chained pyramidal LK of a ``stride``-spaced grid of query-frame pixels (module docstring)."""
    T, H, W = frames.shape[:3]
    q = int(query_frame)
    p0 = grid_points(H, W, stride)
    N = p0.shape[0]
    xy = np.empty((T, N, 2), np.float32)
    alive = np.zeros((T, N), bool)
    xy[q], alive[q] = p0, True
    grey = [None] * T
    grey[q] = _grey(frames[q])
    crit = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 20, 0.03)
    lk = dict(winSize=(window, window), maxLevel=levels, criteria=crit)
    for step in (1, -1):
        for t in range(q + step, T if step > 0 else -1, step):
            a = t - step
            if grey[t] is None:
                grey[t] = _grey(frames[t])
            xy[t] = xy[a]
            idx = np.flatnonzero(alive[a])
            if idx.size == 0:
                continue
            # OpenCV's LK uses integer-centred coordinates (pixel centre at 0): shift by 0.5.
            pa = (xy[a, idx] - 0.5).reshape(-1, 1, 2)
            pb, st, _ = cv2.calcOpticalFlowPyrLK(grey[a], grey[t], pa, None, **lk)
            pr, st2, _ = cv2.calcOpticalFlowPyrLK(grey[t], grey[a], pb, None, **lk)
            pb, pr = pb.reshape(-1, 2) + 0.5, pr.reshape(-1, 2) + 0.5
            fb = np.linalg.norm(pr - xy[a, idx], axis=-1)
            inside = (pb[:, 0] >= 0) & (pb[:, 0] < W) & (pb[:, 1] >= 0) & (pb[:, 1] < H)
            ok = (
                (st.ravel() == 1)
                & (st2.ravel() == 1)
                & (fb < fb_threshold)
                & inside
                & np.isfinite(pb).all(-1)
            )
            xy[t, idx[ok]] = pb[ok]
            alive[t, idx[ok]] = True
    return SparseGridTracks(query_xy=p0, xy=xy, alive=alive, query_frame=q)


def nearest_dense(
    sparse: SparseGridTracks,
    t: int,
    H: int,
    W: int,
) -> np.ndarray:  # [H, W, 2] dense positions in frame t of every query-frame pixel
    """DOT's nearest-track interpolation of the live tracks of frame ``t``."""
    grid = pixel_grid(H, W, np.float32)
    idx = np.flatnonzero(sparse.alive[t])
    if idx.size == 0:
        return grid
    disp = sparse.xy[t, idx] - sparse.query_xy[idx]  # [n, 2]
    ij = np.floor(sparse.query_xy[idx]).astype(np.int64)
    label = np.full((H, W), -1, np.int64)
    label[ij[:, 1], ij[:, 0]] = np.arange(idx.size)
    _, (ni, nj) = distance_transform_edt(label < 0, return_indices=True)
    return grid + disp[label[ni, nj]]


def dense_init(
    frames: np.ndarray,  # [T, H, W, 3] uint8
    depth: np.ndarray | None,  # [T, H, W] metres
    query_frame: int = 0,
    stride: int = 4,
    targets: list[int] | None = None,
) -> tuple[np.ndarray, np.ndarray]:  # xy [T', H, W, 2], depth [T', H, W] for ``targets`` (all frames)
    """Initial dense positions and depths of every query-frame pixel in the target frames."""
    T, H, W = frames.shape[:3]
    sparse = lk_grid_tracks(frames, query_frame, stride=stride)
    targets = list(range(T)) if targets is None else list(targets)
    xy = np.stack([nearest_dense(sparse, t, H, W) for t in targets])
    d_q = np.ones((H, W), np.float32) if depth is None else np.asarray(depth[query_frame], np.float32)
    return xy, np.broadcast_to(d_q, (len(targets), H, W)).copy()
