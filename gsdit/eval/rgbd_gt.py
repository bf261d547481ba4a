"""Ground-truth tracks from posed RGB-D video of a static scene (7-Scenes, ../shared/data/rgbd-7scenes).

In a static scene every pixel's track follows from its depth and the camera poses (data README):

    x_t = inv(c2w_t) · c2w_q · z_q(p) K⁻¹ (p, 1),       p_t = π(K x_t),       depth_t = z of x_t,

for query-frame pixel p with sensor depth z_q(p). Visibility at frame t compares the track's depth with
frame t's own sensor depth d_t at the pixel that contains p_t (nearest: the pixel whose square contains
the continuous position):

* **visible** when p_t is inside the frame, x_t is in front of the camera and
  ``|d_t − z_t| ≤ RGBD_TOL_ABS + RGBD_TOL_REL · z_t`` (2 cm + 2 % of the depth: 4 cm at 1 m, 8 cm at 3 m;
  on this recording the 95th percentile of |d_t − z_t| over all in-frame pixels is 2–3.5 cm for
  baselines up to 10 cm — Kinect noise and quantisation, pose error, imperfect colour-depth registration —
  while occluders in the office scenes are tens of centimetres nearer);
* **occluded** when that depth is valid and disagrees (something nearer, or the surface moved out of the
  measured surface);
* **not evaluable** when p_t lands on a pixel *without* sensor depth (0), when the query pixel itself has
  no depth (no track at all), or where x_t is behind the camera. Rule: such (track, frame) pairs are
  marked *occluded* in ``visible`` (a tracker that calls them visible loses occlusion accuracy there) and
  flagged in ``evaluable``; the benchmark queries (:mod:`gsdit.eval.videos`) are only drawn from query
  pixels with depth. Out-of-frame points are evaluable and occluded, as in TAP-Vid.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gsdit.core.depth import valid_depth
from gsdit.core.tracks import Tracks
from gsdit.errors import InputError

__all__ = ["RGBD_TOL_ABS", "RGBD_TOL_REL", "RGBDGroundTruth", "rgbd_tracks"]

RGBD_TOL_ABS = 0.02
"""Absolute depth-agreement tolerance of RGB-D visibility, metres."""
RGBD_TOL_REL = 0.02
"""Relative depth-agreement tolerance of RGB-D visibility (fraction of the track's depth)."""


@dataclass
class RGBDGroundTruth:
    tracks: Tracks  # xy [T,H,W,2], depth [T,H,W] (NaN where the query pixel has no depth), visible
    evaluable: np.ndarray  # [T, H, W] bool: the visibility of this (track, frame) could be decided
    query_valid: np.ndarray  # [H, W] bool: the query pixel has sensor depth


def rgbd_tracks(
    depth: np.ndarray,  # [T, H, W] float32 sensor depth, metres, 0 = none
    K: np.ndarray,  # [3, 3]
    c2w: np.ndarray,  # [T, 4, 4] camera-to-world
    query_frame: int = 0,
    tol_abs: float = RGBD_TOL_ABS,
    tol_rel: float = RGBD_TOL_REL,
) -> RGBDGroundTruth:
    """Dense ground-truth tracks of every query-frame pixel of a static scene (module docstring)."""
    depth = np.asarray(depth, dtype=np.float32)
    K = np.asarray(K, dtype=np.float64)
    c2w = np.asarray(c2w, dtype=np.float64)
    if depth.ndim != 3:
        raise InputError(f"depth must be [T,H,W], got {depth.shape}")
    T, H, W = depth.shape
    if K.shape != (3, 3) or c2w.shape != (T, 4, 4):
        raise InputError(f"need K [3,3] and c2w [{T},4,4], got {K.shape} and {c2w.shape}")
    q = int(query_frame)
    if not 0 <= q < T:
        raise InputError(f"query_frame {query_frame} outside 0..{T - 1}")
    d_q = depth[q].astype(np.float64)
    valid_q = valid_depth(d_q)
    ys, xs = np.meshgrid(np.arange(H) + 0.5, np.arange(W) + 0.5, indexing="ij")
    fx, fy, cx, cy = K[0, 0], K[1, 1], K[0, 2], K[1, 2]
    z = np.where(valid_q, d_q, np.nan)
    X_q = np.stack([(xs - cx) / fx * z, (ys - cy) / fy * z, z], axis=-1).reshape(-1, 3)  # camera q

    xy = np.empty((T, H, W, 2), np.float32)
    zt = np.empty((T, H, W), np.float32)
    visible = np.zeros((T, H, W), bool)
    evaluable = np.zeros((T, H, W), bool)
    for t in range(T):
        M = np.linalg.inv(c2w[t]) @ c2w[q]  # camera q -> camera t
        x = X_q @ M[:3, :3].T + M[:3, 3]
        with np.errstate(divide="ignore", invalid="ignore"):
            u = fx * x[:, 0] / x[:, 2] + cx
            v = fy * x[:, 1] / x[:, 2] + cy
        front = x[:, 2] > 0
        inside = front & (u >= 0) & (u < W) & (v >= 0) & (v < H)
        j = np.clip(np.floor(np.nan_to_num(u)).astype(np.int64), 0, W - 1)
        i = np.clip(np.floor(np.nan_to_num(v)).astype(np.int64), 0, H - 1)
        d_t = depth[t][i, j].astype(np.float64)
        has = valid_depth(d_t)
        agree = np.abs(d_t - x[:, 2]) <= tol_abs + tol_rel * x[:, 2]
        xy[t] = np.stack([u, v], axis=-1).reshape(H, W, 2)
        zt[t] = x[:, 2].reshape(H, W)
        visible[t] = (inside & has & agree).reshape(H, W)
        evaluable[t] = (valid_q.reshape(-1) & front & (~inside | has)).reshape(H, W)
    tracks = Tracks(xy=xy, depth=zt, visible=visible, query_frame=q, K=K)
    return RGBDGroundTruth(tracks=tracks, evaluable=evaluable, query_valid=valid_q)
