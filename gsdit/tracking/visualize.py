"""Track visualisation: a regular grid of query points drawn over the video with short fading trails.

Every ``stride``-th pixel of the query frame (rows and columns ``stride // 2, stride // 2 + stride, ...``)
is drawn in every frame t at its tracked position ``xy_t``:

- a filled disc of ``radius`` px where the track says *visible*, a hollow ring (1 px line) where it
  says *occluded*, so the point's own pixels stay readable under the ring;
- a trail of line segments through its last ``trail`` positions, ``xy_{t-k} → xy_{t-k+1}`` for
  k = 1..trail, drawn only where the point is visible at both ends of the segment (a trail never bridges
  an occlusion); segment k is blended with opacity ``1 − k / (trail + 1)``, so older segments fade.

Each point keeps one colour for the whole video, given by where it is in the *query* frame
(:func:`query_colors`): the optical-flow colour wheel applied to position — hue is the angle of the query
point about the image centre (0° = right of centre → red, 90° = below → yellow-green, ...), saturation
grows from 0.3 at the centre to 1 at the corners, value 1. Neighbouring points get neighbouring colours, so
a coherent motion shows as a smooth colour patch moving together and a tracking failure as a point of the
wrong colour in a patch.

Drawing uses OpenCV with anti-aliasing (``cv2.LINE_AA``) at 1/16 px precision. Continuous pixel
coordinates have pixel centres at (j + 0.5, i + 0.5) (DESIGN.md); OpenCV puts them at (j, i), so positions
are shifted by −0.5 before drawing.
"""

from __future__ import annotations

import os
from pathlib import Path

import cv2
import numpy as np

from gsdit.core.tracks import Tracks
from gsdit.errors import InputError
from gsdit.io.video import write_video

__all__ = ["draw_tracks", "query_colors", "query_grid", "write_track_video"]

_SHIFT = 4  # fractional bits of the OpenCV coordinates (1/16 px)
_SCALE = float(1 << _SHIFT)
_MIN_SATURATION = 0.3


def query_grid(height: int, width: int, stride: int) -> tuple[np.ndarray, np.ndarray]:
    """Rows [N] and columns [N] of the drawn query pixels: every ``stride``-th, from ``stride // 2``."""
    if int(stride) < 1:
        raise InputError(f"stride must be >= 1, got {stride}")
    s = int(stride)
    rows = np.arange(min(s // 2, height - 1), height, s)
    cols = np.arange(min(s // 2, width - 1), width, s)
    ii, jj = np.meshgrid(rows, cols, indexing="ij")
    return ii.reshape(-1), jj.reshape(-1)


def query_colors(
    xy: np.ndarray,  # [N, 2] continuous query-frame positions
    height: int,
    width: int,
) -> np.ndarray:  # [N, 3] uint8 RGB
    """The colour of each query position: hue = angle about the image centre, saturation ∝ radius.

    HSV with H = atan2(y − H/2, x − W/2) (image axes: y down, so hue turns clockwise on screen),
    S = 0.3 + 0.7 · r / r_max (r_max = the half diagonal), V = 1.
    """
    xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    dx, dy = xy[:, 0] - width / 2.0, xy[:, 1] - height / 2.0
    hue = np.mod(np.arctan2(dy, dx), 2 * np.pi) / (2 * np.pi)  # [0, 1)
    r_max = max(np.hypot(width / 2.0, height / 2.0), 1e-9)
    sat = _MIN_SATURATION + (1 - _MIN_SATURATION) * np.clip(np.hypot(dx, dy) / r_max, 0, 1)
    # HSV → RGB (V = 1): each channel is 1 − S · clamp(min(k, 4 − k), 0, 1) with k = (n + 6H) mod 6.
    rgb = np.empty((xy.shape[0], 3))
    for c, n in enumerate((5.0, 3.0, 1.0)):
        k = np.mod(n + 6 * hue, 6)
        rgb[:, c] = 1 - sat * np.clip(np.minimum(k, 4 - k), 0, 1)
    return np.round(rgb * 255).astype(np.uint8)


def _fixed(xy: np.ndarray) -> np.ndarray:  # [..., 2] continuous → OpenCV fixed-point int32
    return np.round((xy - 0.5) * _SCALE).astype(np.int32)


def draw_tracks(
    frames: np.ndarray,  # [T, H, W, 3] uint8
    tracks: Tracks,  # shape (T, H, W)
    stride: int = 16,
    trail: int = 8,
    radius: int = 3,
) -> np.ndarray:  # [T, H, W, 3] uint8
    """The frames with the tracks of a ``stride`` grid of query pixels drawn on them (module docstring)."""
    frames = np.asarray(frames)
    if frames.ndim != 4 or frames.shape[-1] != 3 or frames.dtype != np.uint8:
        raise InputError(f"frames must be uint8 [T,H,W,3], got {frames.dtype} {frames.shape}")
    T, H, W = frames.shape[:3]
    if tracks.shape != (T, H, W):
        raise InputError(f"tracks are {tracks.shape}, the frames are {(T, H, W)}")
    if int(trail) < 0:
        raise InputError(f"trail must be >= 0, got {trail}")
    if int(radius) < 1:
        raise InputError(f"radius must be >= 1, got {radius}")
    trail, radius = int(trail), int(radius)

    # 1. The drawn points: their positions in every frame, visibility and colour.
    ii, jj = query_grid(H, W, stride)
    xy = tracks.xy[:, ii, jj].astype(np.float64)  # [T, N, 2]
    margin = radius + 2.0
    ok = np.all(np.isfinite(xy), axis=-1)
    ok &= (
        (xy[..., 0] > -margin)
        & (xy[..., 0] < W + margin)
        & (xy[..., 1] > -margin)
        & (xy[..., 1] < H + margin)
    )
    vis = tracks.visible[:, ii, jj] & ok  # [T, N]
    pts = _fixed(np.where(ok[..., None], xy, 0.0)).tolist()  # [T][N][2] Python ints for OpenCV
    colors = [tuple(int(v) for v in c) for c in query_colors(np.stack([jj + 0.5, ii + 0.5], -1), H, W)]

    out = frames.copy()
    for t in range(T):
        img = out[t]
        # 2. Trails, oldest first: segment k joins frames t-k and t-k+1, both visible.
        for k in range(min(trail, t), 0, -1):
            seg = np.flatnonzero(vis[t - k] & vis[t - k + 1])
            if seg.size == 0:
                continue
            layer = np.zeros_like(img)
            cover = np.zeros((H, W), np.uint8)
            for n in seg:
                a, b = pts[t - k][n], pts[t - k + 1][n]
                cv2.line(layer, a, b, colors[n], 1, cv2.LINE_AA, _SHIFT)
                cv2.line(cover, a, b, 255, 1, cv2.LINE_AA, _SHIFT)
            alpha = (1.0 - k / (trail + 1)) * cover[..., None].astype(np.float32) / 255.0
            # the layer is premultiplied by its anti-aliased coverage (drawn on black)
            blended = img * (1.0 - alpha) + layer.astype(np.float32) * (1.0 - k / (trail + 1))
            img[...] = np.clip(np.round(blended), 0, 255).astype(np.uint8)
        # 3. Occluded points as rings, then visible points as discs on top.
        for n in np.flatnonzero(ok[t] & ~vis[t]):
            cv2.circle(img, pts[t][n], radius << _SHIFT, colors[n], 1, cv2.LINE_AA, _SHIFT)
        for n in np.flatnonzero(vis[t]):
            cv2.circle(img, pts[t][n], radius << _SHIFT, colors[n], -1, cv2.LINE_AA, _SHIFT)
    return out


def write_track_video(
    path: str | os.PathLike,
    frames: np.ndarray,  # [T, H, W, 3] uint8
    tracks: Tracks,
    fps: float,
    **kw,  # stride, trail, radius of draw_tracks; crf of write_video
) -> Path:
    """Draw the tracks (:func:`draw_tracks`) and write them as an H.264 mp4, atomically."""
    crf = kw.pop("crf", 18)
    return write_video(path, draw_tracks(frames, tracks, **kw), fps, crf=crf)
