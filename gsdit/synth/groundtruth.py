"""Exact ground-truth tracks of synthetic scenes: where every query point is, at what depth, and whether seen.

A query point is the surface point that the ray through image point ``uv`` of the source camera hits at
the query frame q: an object id m and a point ℓ in that object's local frame (ray cast in float64 by
:func:`gsdit.synth.raycast_pixels`). Rigid motion carries it to every frame t exactly,

    X_t = P_m(t) · ℓ  (world),     x_t = inv(c2w_t) · X_t  (camera t),     (u, v)_t = π(K x_t),

with P_m(t) the object-to-world pose (:meth:`Scene.local_to_world`). Its ``depth`` is the camera-t z of
x_t. Visibility at frame t:

* **out of frame** (not visible) when z ≤ :data:`NEAR_Z` or (u, v) lies outside [0, W) × [0, H)
  (continuous coordinates, DESIGN.md);
* **occluded** (not visible) unless the ray through (u, v) at time t hits the *same object* at the same
  depth: ``id_hit == m`` and ``|z_hit − z| ≤ DEPTH_TOL_ABS + DEPTH_TOL_REL · z``. Because that ray is cast
  through the exact projection of the point, a visible point is re-found up to float64 rounding
  (measured ≤ 3e-13 relative), so the tolerance (1e-9 relative) only absorbs rounding. Occluders in front
  — another object (objects keep ≥ 4 mm from the ground and from each other) or the near side of the same
  sphere or box — are farther, except right at a silhouette, where the two sides of a sphere meet:
  there the smallest measured gap was 5e-6 relative, still 5000× the tolerance.

Query rays that hit nothing (id −1; impossible inside the room of :func:`make_scene`) have NaN position
and depth and are never visible.

:func:`track_points` answers any set of query points; :func:`dense_tracks` every pixel centre of the
query frame, as :class:`gsdit.tracking.Tracks` (``tracks.npz``); :func:`tapvid_arrays` turns dense tracks
into the sparse TAP-Vid / TAPVid-3D arrays the metrics take.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gsdit.camera.intrinsics import pixel_grid
from gsdit.core.pixels import continuous_to_raster
from gsdit.core.tracks import Tracks
from gsdit.errors import InputError
from gsdit.synth.raycast import raycast_pixels
from gsdit.synth.scene import Scene

__all__ = [
    "DEPTH_TOL_ABS",
    "DEPTH_TOL_REL",
    "NEAR_Z",
    "PointTracks",
    "scene_intrinsics",
    "track_points",
    "dense_tracks",
    "pixel_centres",
    "tapvid_arrays",
]

DEPTH_TOL_REL = 1e-9
"""Relative depth tolerance of the visibility test (1 nm per metre of depth)."""
DEPTH_TOL_ABS = 1e-9
"""Absolute depth tolerance of the visibility test, metres."""
NEAR_Z = 1e-6
"""Points with camera z at or below this (metres) are behind the camera: out of frame."""


@dataclass
class PointTracks:
    """Ground-truth tracks of N query points over T frames (float64)."""

    xy: np.ndarray  # [T, N, 2] continuous image position in frame t (NaN for query rays without a hit)
    depth: np.ndarray  # [T, N] camera-t z, metres
    visible: np.ndarray  # [T, N] bool: in frame and not occluded
    in_frame: np.ndarray  # [T, N] bool: z > NEAR_Z and inside the image
    xyz: np.ndarray  # [T, N, 3] camera-t coordinates, metres
    ids: np.ndarray  # [N] int32 object id of each query point (−1: no hit)
    local: np.ndarray  # [N, 3] the point in its object's local frame
    query_frame: int
    K: np.ndarray  # [T, 3, 3] intrinsics of each frame


def scene_intrinsics(scene: Scene, height: int | None = None, width: int | None = None) -> np.ndarray:
    """The scene's K rescaled to ``height`` × ``width`` (as :func:`render_scene` does without ``K``)."""
    H = scene.height if height is None else int(height)
    W = scene.width if width is None else int(width)
    K = scene.K.copy()
    K[0] *= W / scene.width
    K[1] *= H / scene.height
    return K


def pixel_centres(height: int, width: int) -> np.ndarray:  # [H·W, 2] (x, y), row-major
    """Continuous coordinates (j + 0.5, i + 0.5) of every pixel centre, row by row."""
    return pixel_grid(height, width).reshape(-1, 2)


def _resolve_cameras(scene, c2w, K, times, height, width):
    if times is None:
        times = np.arange(scene.num_frames if c2w is None else len(c2w), dtype=np.float64)
    times = np.asarray(times, dtype=np.float64).reshape(-1)
    T = times.shape[0]
    if c2w is None:
        c2w = scene.camera_path(times)
    c2w = np.asarray(c2w, dtype=np.float64)
    if c2w.shape != (T, 4, 4) or not np.all(np.isfinite(c2w)):
        raise InputError(f"c2w must be finite [{T},4,4] (one per time), got {c2w.shape}")
    if K is None:
        K = scene_intrinsics(scene, height, width)
    K = np.asarray(K, dtype=np.float64)
    if K.shape == (3, 3):
        K = np.broadcast_to(K, (T, 3, 3))
    if K.shape != (T, 3, 3):
        raise InputError(f"K must be [3,3] or [{T},3,3], got {K.shape}")
    return times, c2w, np.array(K)


def track_points(
    scene: Scene,
    query_frame: int,
    uv: np.ndarray,  # [N, 2] continuous image points of the query frame
    c2w: np.ndarray | None = None,  # [T, 4, 4]; default the scene's source cameras at `times`
    K: np.ndarray | None = None,  # [3, 3] or [T, 3, 3]; default scene.K rescaled to height × width
    times: np.ndarray | None = None,  # [T] scene time of each frame; default 0..T−1
    height: int | None = None,
    width: int | None = None,
) -> PointTracks:
    """Exact 2D/3D tracks and visibility of the surface points seen at ``uv`` in frame ``query_frame``.

    See the module docstring for the definitions and the visibility tolerance.
    """
    H = scene.height if height is None else int(height)
    W = scene.width if width is None else int(width)
    times, c2w, K = _resolve_cameras(scene, c2w, K, times, H, W)
    T = times.shape[0]
    q = int(query_frame)
    if not 0 <= q < T:
        raise InputError(f"query_frame {query_frame} outside 0..{T - 1}")
    uv = np.asarray(uv, dtype=np.float64).reshape(-1, 2)
    N = uv.shape[0]

    # 1. The query points: object id and local point, from the exact ray cast of the query frame.
    _, ids, local = raycast_pixels(scene, c2w[q], K[q], float(times[q]), uv)
    hit = ids >= 0
    safe_ids = np.where(hit, ids, 0)

    xy = np.full((T, N, 2), np.nan)
    depth = np.full((T, N), np.nan)
    xyz = np.full((T, N, 3), np.nan)
    in_frame = np.zeros((T, N), dtype=bool)
    visible = np.zeros((T, N), dtype=bool)
    for t in range(T):
        # 2. Rigid motion to frame t, into camera t, projection.
        X = scene.local_to_world(safe_ids, local, float(times[t]))  # [N, 3] world
        w2c = np.linalg.inv(c2w[t])
        x = X @ w2c[:3, :3].T + w2c[:3, 3]
        z = x[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            p = x @ K[t].T
            u = p[:, 0] / p[:, 2]
            v = p[:, 1] / p[:, 2]
        xyz[t] = np.where(hit[:, None], x, np.nan)
        xy[t, :, 0] = np.where(hit, u, np.nan)
        xy[t, :, 1] = np.where(hit, v, np.nan)
        depth[t] = np.where(hit, z, np.nan)
        inside = hit & (z > NEAR_Z) & (u >= 0) & (u < W) & (v >= 0) & (v < H)
        in_frame[t] = inside
        # 3. Occlusion: re-cast the rays through the projections of the in-frame points.
        idx = np.flatnonzero(inside)
        if idx.size:
            z_hit, id_hit, _ = raycast_pixels(scene, c2w[t], K[t], float(times[t]), np.stack([u, v], -1)[idx])
            same = (id_hit == ids[idx]) & (np.abs(z_hit - z[idx]) <= DEPTH_TOL_ABS + DEPTH_TOL_REL * z[idx])
            visible[t, idx] = same
    return PointTracks(
        xy=xy,
        depth=depth,
        visible=visible,
        in_frame=in_frame,
        xyz=xyz,
        ids=ids.astype(np.int32),
        local=local,
        query_frame=q,
        K=K,
    )


def dense_tracks(
    scene: Scene,
    query_frame: int = 0,
    c2w: np.ndarray | None = None,  # [T, 4, 4]
    K: np.ndarray | None = None,  # [3, 3] or [T, 3, 3]
    times: np.ndarray | None = None,  # [T]
    height: int | None = None,
    width: int | None = None,
) -> Tracks:
    """Exact dense tracks of every pixel centre of the query frame (the ``tracks.npz`` arrays).

    ``xy`` [T, H, W, 2], ``depth`` [T, H, W] and ``visible`` [T, H, W] as :class:`Tracks` (float32); the
    query frame row is the pixel grid itself, visible wherever a surface was hit.
    """
    H = scene.height if height is None else int(height)
    W = scene.width if width is None else int(width)
    pt = track_points(scene, query_frame, pixel_centres(H, W), c2w, K, times, H, W)
    T = pt.xy.shape[0]
    Ks = pt.K
    return Tracks(
        xy=pt.xy.reshape(T, H, W, 2).astype(np.float32),
        depth=pt.depth.reshape(T, H, W).astype(np.float32),
        visible=pt.visible.reshape(T, H, W),
        query_frame=pt.query_frame,
        K=Ks[0] if np.allclose(Ks, Ks[:1]) else Ks,
    )


def tapvid_arrays(
    tracks: Tracks,
    query_pixels: np.ndarray,  # [N, 2] int (row i, column j) of query-frame pixels
    raster_hw: tuple[int, int] | None = (256, 256),
) -> dict[str, np.ndarray]:
    """Sparse TAP-Vid / TAPVid-3D arrays of the tracks of the given query-frame pixels (unbatched).

    Returns ``query_points`` [N, 3] (t, y, x) and ``target_points`` [N, T, 2] (x, y) in raster coordinates
    of a ``raster_hw`` image (the official 256×256 evaluation frames; None keeps the image's own raster,
    pixel centres at integers), ``occluded`` [N, T] bool, and ``tracks_xyz`` [N, T, 3] camera-t points
    (metres; needs ``tracks.K``). Add a leading batch axis for :func:`compute_tapvid_metrics`.
    """
    T, H, W = tracks.shape
    qp = np.asarray(query_pixels, dtype=np.int64).reshape(-1, 2)
    if qp.size and (qp[:, 0].min() < 0 or qp[:, 0].max() >= H or qp[:, 1].min() < 0 or qp[:, 1].max() >= W):
        raise InputError(f"query pixels must lie in the {H}x{W} query frame")
    xy = tracks.xy[:, qp[:, 0], qp[:, 1]].astype(np.float64).transpose(1, 0, 2)  # [N, T, 2]
    z = tracks.depth[:, qp[:, 0], qp[:, 1]].astype(np.float64).T  # [N, T]
    occluded = ~tracks.visible[:, qp[:, 0], qp[:, 1]].T
    q = tracks.query_frame
    raster = continuous_to_raster(
        xy, image_hw=(H, W) if raster_hw is not None else None, raster_hw=raster_hw or (H, W)
    )
    query_points = np.stack([np.full(len(qp), float(q)), raster[:, q, 1], raster[:, q, 0]], axis=-1)
    out = {"query_points": query_points, "target_points": raster, "occluded": occluded}
    if tracks.K is not None:
        Ks = tracks.K if tracks.K.ndim == 3 else np.broadcast_to(tracks.K, (T, 3, 3))
        fx, fy, cx, cy = Ks[:, 0, 0], Ks[:, 1, 1], Ks[:, 0, 2], Ks[:, 1, 2]
        X = (xy[..., 0] - cx) / fx * z
        Y = (xy[..., 1] - cy) / fy * z
        out["tracks_xyz"] = np.stack([X, Y, z], axis=-1)
    return out
