"""Weight-free dense tracking baselines: zero motion ("init") and chained DIS optical flow ("dis").

Both return dense :class:`Tracks` of every query-frame pixel, like D3D-PT.

``init`` — the floor any tracker must clear: every pixel stays where it is (xy_t = xy_q), keeps its
query-frame depth (d_t = depth_q) and is predicted visible in every frame.

``dis`` — OpenCV's DIS optical flow (Kroeger et al., ECCV 2016; ``cv2.DISOpticalFlow_create`` with preset
``MEDIUM`` on grey frames) between consecutive frames, chained from the query frame q:

    x_{t+1} = x_t + F_{t→t+1}(x_t)   for t ≥ q,        x_{t−1} = x_t + F_{t→t−1}(x_t)   for t ≤ q,

where F(x) is sampled bilinearly (``cv2.remap``, border replicated). Visibility is a forward-backward
check of every step (Sundaram et al., ECCV 2010): with f = F_{a→b}(x_a) and b = F_{b→a}(x_a + f), the step
is consistent when |f + b|² ≤ 0.01 (|f|² + |b|²) + 0.5 px² (Sundaram's constants). A track is visible
at frame t when it is inside the frame and the step into frame t passes the check. Chained flow cannot
re-find a point after an occlusion: its position keeps following the flow (usually the occluder), and the
check marks only the frames where the flow itself is inconsistent. (``sticky=True`` keeps a track lost
after its first failed step instead; on the benchmarks that lowers occlusion accuracy on real video, where
noise makes single steps fail, and barely changes the synthetic scores.) Depth is read
from each frame's depth map at the tracked position with *nearest* sampling (bilinear sampling would
blend foreground and background depths at edges); where that map has no measurement (0 or non-finite)
the track keeps its last valid depth.
"""

from __future__ import annotations

import logging

import cv2
import numpy as np

from gsdit.camera.intrinsics import pixel_grid
from gsdit.core.depth import valid_depth
from gsdit.core.tracks import Tracks
from gsdit.errors import InputError

__all__ = [
    "DIS_PRESET",
    "FB_ALPHA",
    "FB_BETA",
    "InitTracker",
    "DISTracker",
    "sample_bilinear",
    "sample_nearest",
]

logger = logging.getLogger(__name__)

DIS_PRESET = cv2.DISOPTICAL_FLOW_PRESET_MEDIUM
"""DIS preset of the ``dis`` baseline (MEDIUM: 3 px patches, finest scale 1; see OpenCV's DIS docs)."""
FB_ALPHA = 0.01
FB_BETA = 0.5  # px²
_DIS_MIN_SIZE = 16  # frames smaller than this are padded for OpenCV's DIS (it refuses < 12 px)


def sample_bilinear(
    field: np.ndarray,  # [H, W, C] float32 values at pixel centres
    xy: np.ndarray,  # [..., 2] continuous positions
) -> np.ndarray:  # [..., C]
    """Bilinear sampling at continuous positions (pixel centres at +0.5), borders replicated."""
    shape = xy.shape[:-1]
    pts = xy.reshape(-1, 2).astype(np.float32) - 0.5
    n = pts.shape[0]
    cols = 1024  # cv2.remap maps must stay below 32767 on each side
    pad = (-n) % cols
    if pad:
        pts = np.concatenate([pts, np.zeros((pad, 2), np.float32)])
    pts = pts.reshape(-1, cols, 2)
    out = cv2.remap(
        np.ascontiguousarray(field, dtype=np.float32),
        np.ascontiguousarray(pts[..., 0]),
        np.ascontiguousarray(pts[..., 1]),
        cv2.INTER_LINEAR,
        borderMode=cv2.BORDER_REPLICATE,
    )
    out = out.reshape(-1, field.shape[2] if field.ndim == 3 else 1)[:n]
    return out.reshape(*shape, -1)


def sample_nearest(
    image: np.ndarray,  # [H, W] values at pixel centres
    xy: np.ndarray,  # [..., 2] continuous positions
) -> tuple[np.ndarray, np.ndarray]:  # values [...], inside [...] bool
    """The value of the pixel containing each position, and whether the position is inside the image."""
    H, W = image.shape[:2]
    x, y = xy[..., 0], xy[..., 1]
    inside = np.isfinite(x) & np.isfinite(y) & (x >= 0) & (x < W) & (y >= 0) & (y < H)
    j = np.clip(np.floor(np.nan_to_num(x)).astype(np.int64), 0, W - 1)
    i = np.clip(np.floor(np.nan_to_num(y)).astype(np.int64), 0, H - 1)
    return image[i, j], inside


def _check_inputs(frames: np.ndarray, depth: np.ndarray | None, K: np.ndarray) -> tuple:
    """frames uint8 [T,H,W,3] with T, H, W >= 1; depth None or [T,H,W]; K finite with fx, fy > 0."""
    frames = np.asarray(frames)
    if frames.ndim != 4 or frames.shape[-1] != 3 or frames.dtype != np.uint8:
        raise InputError(f"frames must be uint8 [T,H,W,3], got {frames.dtype} {frames.shape}")
    T, H, W = frames.shape[:3]
    if min(T, H, W) < 1:
        raise InputError(f"frames must hold at least one frame of at least 1x1 pixels, got {frames.shape}")
    if depth is not None:
        depth = np.asarray(depth)
        if depth.dtype == object or not (np.issubdtype(depth.dtype, np.number) or depth.dtype == bool):
            raise InputError(f"depth must be a numeric array, got dtype {depth.dtype}")
        depth = depth.astype(np.float32)
        if depth.shape != (T, H, W):
            raise InputError(f"depth must be [T,H,W] = {(T, H, W)} like the frames, got {depth.shape}")
    K = np.asarray(K)
    if K.dtype == object or not np.issubdtype(K.dtype, np.number):
        raise InputError(f"K must be a finite 3x3 matrix, got dtype {K.dtype}")
    K = K.astype(np.float64)
    if K.shape != (3, 3) or not np.all(np.isfinite(K)):
        raise InputError(f"K must be a finite 3x3 matrix, got shape {K.shape}")
    if not (K[0, 0] > 0 and K[1, 1] > 0):
        raise InputError(f"K must have positive focal lengths, got fx={K[0, 0]:g}, fy={K[1, 1]:g}")
    return frames, depth, K


def _valid_depth(d: np.ndarray) -> np.ndarray:
    return valid_depth(d)


class InitTracker:
    """Zero-motion tracks with the query frame's depth, every point visible (the ``init`` baseline)."""

    def __init__(self, frames: np.ndarray, depth: np.ndarray | None, K: np.ndarray) -> None:
        self.frames, self.depth, self.K = _check_inputs(frames, depth, K)

    def track(self, query_frame: int = 0) -> Tracks:
        T, H, W = self.frames.shape[:3]
        grid = pixel_grid(H, W, np.float32)
        d_q = np.ones((H, W), np.float32) if self.depth is None else self.depth[query_frame]
        return Tracks(
            xy=np.broadcast_to(grid, (T, H, W, 2)).copy(),
            depth=np.broadcast_to(d_q, (T, H, W)).copy(),
            visible=np.ones((T, H, W), dtype=bool),
            query_frame=query_frame,
            K=self.K,
        )


class DISTracker:
    """Chained DIS optical flow with a forward-backward check (the ``dis`` baseline).

    Frame-to-frame flows are computed once per pair and cached, so tracking the same video from several
    query frames (sparse benchmark queries) costs one flow per pair and direction.
    """

    def __init__(
        self,
        frames: np.ndarray,  # [T, H, W, 3] uint8
        depth: np.ndarray | None,  # [T, H, W] metres
        K: np.ndarray,  # [3, 3]
        preset: int = DIS_PRESET,
        fb_alpha: float = FB_ALPHA,
        fb_beta: float = FB_BETA,
        sticky: bool = False,
    ) -> None:
        self.frames, self.depth, self.K = _check_inputs(frames, depth, K)
        self.fb_alpha, self.fb_beta, self.sticky = float(fb_alpha), float(fb_beta), bool(sticky)
        self.grey = [cv2.cvtColor(f, cv2.COLOR_RGB2GRAY) for f in self.frames]
        self._dis = cv2.DISOpticalFlow_create(preset)
        self._flows: dict[tuple[int, int], np.ndarray] = {}

    def flow(self, a: int, b: int) -> np.ndarray:  # [H, W, 2] float32: frame a + flow ≈ frame b
        key = (a, b)
        if key not in self._flows:
            ga, gb = self.grey[a], self.grey[b]
            H, W = ga.shape
            ph, pw = max(0, _DIS_MIN_SIZE - H), max(0, _DIS_MIN_SIZE - W)
            if ph or pw:  # OpenCV's DIS needs >= 12 px: pad small frames by edge replication, then crop
                ga, gb = (cv2.copyMakeBorder(g, 0, ph, 0, pw, cv2.BORDER_REPLICATE) for g in (ga, gb))
            self._flows[key] = np.ascontiguousarray(self._dis.calc(ga, gb, None)[:H, :W])
        return self._flows[key]

    def track(self, query_frame: int = 0) -> Tracks:
        T, H, W = self.frames.shape[:3]
        q = int(query_frame)
        xy = np.empty((T, H, W, 2), np.float32)
        vis = np.empty((T, H, W), bool)
        dep = np.empty((T, H, W), np.float32)
        xy[q] = pixel_grid(H, W, np.float32)
        vis[q] = True
        if self.depth is None:
            dep[q] = 1.0
        else:
            dep[q] = np.where(_valid_depth(self.depth[q]), self.depth[q], 0.0)
        for step in (1, -1):  # forward to later frames, backward to earlier ones
            for t in range(q + step, T if step > 0 else -1, step):
                a = t - step
                f = sample_bilinear(self.flow(a, t), xy[a])
                xy[t] = xy[a] + f
                b = sample_bilinear(self.flow(t, a), xy[t])
                err = np.sum((f + b) ** 2, axis=-1)
                ok = err <= self.fb_alpha * (np.sum(f * f, axis=-1) + np.sum(b * b, axis=-1)) + self.fb_beta
                if self.depth is None:
                    dep[t] = 1.0
                    inside = sample_nearest(np.zeros((H, W), np.float32), xy[t])[1]
                else:
                    d, inside = sample_nearest(self.depth[t], xy[t])
                    good = inside & _valid_depth(d)
                    dep[t] = np.where(good, d, dep[a])  # keep the last valid depth
                vis[t] = (vis[a] if self.sticky else True) & ok & inside
        return Tracks(xy=xy, depth=dep, visible=vis, query_frame=q, K=self.K)
