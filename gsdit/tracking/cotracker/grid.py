"""CoTracker3 grid tracks for the D3D-PT initialisation, and the coordinate conversions they need.

:func:`cotracker_grid_tracks` returns the same :class:`~gsdit.tracking.init.SparseGridTracks` as
:func:`~gsdit.tracking.init.lk_grid_tracks` (same grid); the conventions are those of
:mod:`gsdit.tracking.cotracker`.
"""

from __future__ import annotations

import logging
import math

import numpy as np
import torch
import torch.nn.functional as F
from torch import Tensor

from gsdit.errors import InputError
from gsdit.tracking.cotracker.models import CoTracker3Offline, CoTracker3Online
from gsdit.tracking.init import SparseGridTracks, grid_points

__all__ = ["cotracker_grid_tracks", "resize_video", "to_model_xy", "from_model_xy"]

logger = logging.getLogger(__name__)


# ----------------------------------------------------------------------------------------------------
# Coordinates and resizing
# ----------------------------------------------------------------------------------------------------


def _scales(image_hw: tuple[int, int], model_hw: tuple[int, int]) -> np.ndarray:  # [2] model px per image px
    (H, W), (h, w) = image_hw, model_hw
    if min(H, W, h, w) < 2:
        raise InputError(f"image {H}x{W} and model {h}x{w} must be at least 2 px on each side")
    return np.array([(w - 1) / (W - 1), (h - 1) / (H - 1)])


def to_model_xy(
    xy: np.ndarray,  # [..., 2] our pixel-centre coordinates in an H×W image
    image_hw: tuple[int, int],
    model_hw: tuple[int, int],
) -> np.ndarray:  # [..., 2] float64 integer-centred coordinates in the resized (model_hw) video
    """x' = (x − ½)·(W'−1)/(W−1): pixel centres j + ½ map to the align-corners resize of column j."""
    return (np.asarray(xy, np.float64) - 0.5) * _scales(image_hw, model_hw)


def from_model_xy(
    xy: np.ndarray,  # [..., 2] integer-centred coordinates in the resized (model_hw) video
    image_hw: tuple[int, int],
    model_hw: tuple[int, int],
) -> np.ndarray:  # [..., 2] float64 pixel-centre coordinates in the H×W image
    """The inverse of :func:`to_model_xy`: x = x'·(W−1)/(W'−1) + ½."""
    return np.asarray(xy, np.float64) / _scales(image_hw, model_hw) + 0.5


def resize_video(
    frames: np.ndarray,  # [T, H, W, 3] uint8
    model_hw: tuple[int, int],
    device: str | torch.device = "cpu",
    chunk: int = 16,
) -> Tensor:  # [1, T, 3, h, w] float32 in [0, 255]
    """Align-corners bilinear resize to the model resolution (the official predictor's)."""
    T = frames.shape[0]
    out = torch.empty((1, T, 3, *model_hw), dtype=torch.float32, device=device)
    for i in range(0, T, chunk):
        x = torch.from_numpy(np.ascontiguousarray(frames[i : i + chunk])).to(device)
        x = x.permute(0, 3, 1, 2).float()
        if tuple(x.shape[-2:]) != tuple(model_hw):
            x = F.interpolate(x, size=tuple(model_hw), mode="bilinear", align_corners=True)
        out[0, i : i + x.shape[0]] = x
    return out


# ----------------------------------------------------------------------------------------------------
# Grid tracks for the D3D-PT initialisation
# ----------------------------------------------------------------------------------------------------


def _track_chunked(
    model: CoTracker3Offline | CoTracker3Online,
    pyramid: list[Tensor],
    queries: Tensor,  # [N, 3] model coordinates
    iters: int,
    chunk: int,
) -> tuple[np.ndarray, np.ndarray]:  # xy [T, N, 2] model pixels, visibility·confidence [T, N]
    """Tracks in ``ceil(N / chunk)`` interleaved subsets: each one covers the whole frame, as the
    official dense mode's sub-grids do, so the joint (track-attention) context stays global."""
    T, N = pyramid[0].shape[1], queries.shape[0]
    xy = np.zeros((T, N, 2), np.float32)
    score = np.zeros((T, N), np.float32)
    n_chunks = max(1, math.ceil(N / chunk))
    for k in range(n_chunks):
        idx = torch.arange(k, N, n_chunks)
        c, v, conf = model.track(pyramid, queries[idx][None], iters)
        xy[:, idx.numpy()] = c[0].float().cpu().numpy()
        score[:, idx.numpy()] = (v[0] * conf[0]).float().cpu().numpy()
    return xy, score


def cotracker_grid_tracks(
    frames: np.ndarray,  # [T, H, W, 3] uint8
    query_frame: int,
    stride: int,
    model: CoTracker3Offline | CoTracker3Online,
    device: str | torch.device | None = None,
    iters: int = 6,
    chunk: int = 1024,
    threshold: float = 0.6,
    amp: bool = False,
) -> SparseGridTracks:
    """CoTracker3 tracks of the ``stride``-spaced pixel grid of the query frame (same grid as LK's).

    The video is resized to the model resolution, the grid is tracked ``chunk`` queries at a time (the
    feature pyramid is computed once), and positions are mapped back to our pixel-centre coordinates.
    ``alive``: visibility × confidence > ``threshold`` and inside the frame (0.6 is the official TAP-Vid
    evaluation's and online predictor's threshold of v·c; the official offline predictor uses v > 0.9);
    ``xy`` holds the model's estimate also where a track is not alive. The query frame holds
    the grid exactly and is alive everywhere (as the official predictor sets it). The offline model tracks
    both ways from any query frame; the online one runs forward on frames q..T−1 and on the reversed frames
    q..0. ``device``: where to run (default: the model's; the model is moved there). ``amp``: bfloat16
    autocast on CUDA.
    """
    frames = np.asarray(frames)
    if frames.ndim != 4 or frames.shape[-1] != 3 or frames.dtype != np.uint8:
        raise InputError(f"frames must be [T, H, W, 3] uint8, got {frames.shape} {frames.dtype}")
    T, H, W = frames.shape[:3]
    q = int(query_frame)
    if not 0 <= q < T:
        raise InputError(f"query_frame {q} outside 0..{T - 1}")
    if int(stride) < 1 or int(chunk) < 1 or int(iters) < 1:
        raise InputError(f"stride, chunk and iters must be >= 1, got {stride}, {chunk}, {iters}")
    if not isinstance(model, CoTracker3Offline | CoTracker3Online):
        raise InputError(f"model must be a CoTracker3 network (load_cotracker3), got {type(model).__name__}")
    stride, chunk, iters = int(stride), int(chunk), int(iters)
    param = next(model.parameters())
    dev = torch.device(device) if device is not None else param.device
    model = model.to(dev).eval()
    model_hw = tuple(model.model_resolution)

    # 1. Queries: the grid in model coordinates
    p0 = grid_points(H, W, stride)
    N = p0.shape[0]
    if N == 0:
        return SparseGridTracks(p0, np.zeros((T, 0, 2), np.float32), np.zeros((T, 0), bool), q)
    xy_m = torch.from_numpy(to_model_xy(p0, (H, W), model_hw)).to(dev, param.dtype)  # [N, 2]

    use_amp = bool(amp) and dev.type == "cuda"
    with torch.inference_mode(), torch.autocast("cuda", dtype=torch.bfloat16, enabled=use_amp):
        # 2. Resize and encode the video once
        video = resize_video(frames, model_hw, dev).to(param.dtype)  # float32 unless the model is float64
        pyramid = model.encode(video)
        logger.debug("CoTracker3 on %d frames, %d queries in chunks of <= %d", T, N, chunk)
        # 3. Track
        if isinstance(model, CoTracker3Offline):
            queries = torch.cat([xy_m.new_full((N, 1), q), xy_m], dim=1)
            xy, score = _track_chunked(model, pyramid, queries, iters, chunk)
        else:
            queries = torch.cat([xy_m.new_zeros(N, 1), xy_m], dim=1)
            xy = np.zeros((T, N, 2), np.float32)
            score = np.zeros((T, N), np.float32)
            xy[q:], score[q:] = _track_chunked(model, [f[:, q:] for f in pyramid], queries, iters, chunk)
            if q > 0:
                back = [f[:, : q + 1].flip(1) for f in pyramid]
                xb, sb = _track_chunked(model, back, queries, iters, chunk)
                xy[:q], score[:q] = xb[:0:-1], sb[:0:-1]
        del pyramid, video

    # 4. Back to our pixel-centre convention; liveness
    xy = from_model_xy(xy, (H, W), model_hw).astype(np.float32)
    inside = (xy[..., 0] >= 0) & (xy[..., 0] < W) & (xy[..., 1] >= 0) & (xy[..., 1] < H)
    alive = (score > threshold) & inside & np.isfinite(xy).all(-1)
    xy[q], alive[q] = p0, True
    return SparseGridTracks(query_xy=p0, xy=xy, alive=alive, query_frame=q)
