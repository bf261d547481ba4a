"""Running D3D-PT on a video: initialisation, padding, streaming over target frames, device and precision.

    from gsdit.tracking.predictor import D3DPTPredictor
    pred = D3DPTPredictor.from_pretrained()            # weights/d3dpt-cpu-small (shipped)
    tracks = pred.track(frames, depth, K, query_frame=0)

or ``gsdit.tracking.track(frames, depth, K, method="d3dpt")``. The reference frame is encoded once; target
frames are refined ``batch_size`` at a time (:meth:`D3DPTPredictor.iter_track` yields them one batch
after another), so the network's working memory does not depend on the video length — only the returned
arrays do. Frames of any size are padded (edge replication) to a multiple of 8, and at least to the
network's ``min_size`` (64 px with 4 correlation levels), and the results cropped.
On CUDA the network runs under bfloat16 autocast by default (``dtype``).

The sparse tracks of the initialisation come from LK (weight-free, default) or, with
``init="cotracker3", init_weights=PATH``, from a CoTracker3 checkpoint (:mod:`gsdit.tracking.cotracker`).
"""

from __future__ import annotations

import functools
import logging
import os
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F

from gsdit.camera.intrinsics import pixel_grid
from gsdit.core.tracks import Tracks
from gsdit.errors import InputError, MethodUnavailable
from gsdit.tracking.baselines import _check_inputs
from gsdit.tracking.cotracker.checkpoint import load_cotracker3
from gsdit.tracking.cotracker.grid import cotracker_grid_tracks
from gsdit.tracking.init import SparseGridTracks, lk_grid_tracks, nearest_dense
from gsdit.tracking.model import D3DPT, FACTOR
from gsdit.tracking.options import check_number
from gsdit.tracking.weights import load_weights, weight_paths
from gsdit.utils.weights import locate, weight_dirs

__all__ = ["D3DPTPredictor", "default_weights", "DEFAULT_WEIGHTS_NAME", "INIT_SOURCES"]

logger = logging.getLogger(__name__)

DEFAULT_WEIGHTS_NAME = "d3dpt-cpu-small"
INIT_SOURCES = ("lk", "cotracker3")


def _weight_dirs() -> list[Path]:
    """Where shipped weights live (:func:`gsdit.utils.weights.weight_dirs`)."""
    return weight_dirs()


def default_weights(name: str = DEFAULT_WEIGHTS_NAME) -> Path:
    """``$GSDIT_WEIGHTS/NAME`` when that variable is set, else the first of :func:`_weight_dirs` holding
    ``NAME.safetensors`` (the repository's ``weights/NAME`` when none does, for the error message)."""
    return locate(name, f"{name}.safetensors", _weight_dirs())


@functools.lru_cache(maxsize=4)
def _cached_model(path: str, device: str) -> D3DPT:
    return load_weights(path, device=device)


def _check(frames, depth, K):
    """The baselines' input checks; a missing depth becomes 1 m everywhere (2D-only tracking)."""
    frames, depth, K = _check_inputs(frames, depth, K)
    if depth is None:
        depth = np.ones(frames.shape[:3], np.float32)
    return frames, depth, K


class D3DPTPredictor:
    """Dense 3D tracks of every query-frame pixel with a trained :class:`D3DPT` network."""

    def __init__(
        self,
        model: D3DPT,
        device: str | torch.device | None = None,
        dtype: torch.dtype | None = None,  # autocast dtype; default bfloat16 on CUDA, float32 on CPU
        batch_size: int | None = None,  # target frames per forward; default 8 on CUDA, 2 on CPU
        iters: int | None = None,  # refinement iterations (default: the model's)
        init: str = "lk",  # sparse source of the initialisation: "lk" (weight-free) or "cotracker3"
        init_weights=None,  # CoTracker3: a checkpoint path (.pth / .safetensors) or a loaded network
        init_stride: int | None = None,  # grid spacing of the sparse tracks (px); default 4 LK, 8 CoTracker3
    ) -> None:
        self.device = torch.device(device or ("cuda" if torch.cuda.is_available() else "cpu"))
        self.model = model.to(self.device).eval()
        cuda = self.device.type == "cuda"
        self.dtype = dtype or (torch.bfloat16 if cuda else torch.float32)
        self.batch_size = int(batch_size or (8 if cuda else 2))
        if self.batch_size < 1:
            raise InputError(f"batch_size must be >= 1, got {batch_size}")
        self.iters = None if iters is None else check_number("D3D-PT option", "iters", iters, True, 1)
        if init not in INIT_SOURCES:
            raise InputError(f"init must be one of {', '.join(INIT_SOURCES)}, got {init!r}")
        if (init == "cotracker3") != (init_weights is not None):
            raise InputError("init_weights (a CoTracker3 checkpoint) goes with init='cotracker3', only there")
        self.init = init
        if init_stride is None:
            init_stride = 8 if init == "cotracker3" else 4
        self.init_stride = int(init_stride)
        if self.init_stride < 1:
            raise InputError(f"init_stride must be >= 1, got {init_stride}")
        self.cotracker = None
        if init == "cotracker3":
            if isinstance(init_weights, torch.nn.Module):  # an already loaded network
                self.cotracker = init_weights.to(self.device).eval()
            else:
                self.cotracker = load_cotracker3(init_weights, device=self.device)

    def sparse_tracks(self, frames: np.ndarray, query_frame: int) -> SparseGridTracks:
        """The sparse grid tracks of the initialisation (LK, or CoTracker3 under bf16 on CUDA)."""
        if self.cotracker is None:
            return lk_grid_tracks(frames, query_frame, stride=self.init_stride)
        amp = self.device.type == "cuda" and self.dtype == torch.bfloat16
        return cotracker_grid_tracks(frames, query_frame, self.init_stride, self.cotracker, amp=amp)

    @classmethod
    def from_pretrained(cls, path: str | os.PathLike | None = None, device=None, **kw) -> D3DPTPredictor:
        """Load ``path`` (``NAME``, ``NAME.safetensors`` or a folder; default: the shipped weights).

        Without ``path`` and without shipped weights: :class:`~gsdit.errors.MethodUnavailable`.
        """
        dev = str(torch.device(device or ("cuda" if torch.cuda.is_available() else "cpu")))
        p = default_weights() if path is None else Path(path)
        st, _ = weight_paths(p)
        if path is None and not st.is_file():
            raise MethodUnavailable(
                f"method 'd3dpt' needs trained weights; none at {p} (pass weights / --weights PATH, "
                "or set GSDIT_WEIGHTS)"
            )
        return cls(_cached_model(str(st.resolve()), dev), device=dev, **kw)

    def _tensor(self, a: np.ndarray) -> torch.Tensor:
        return torch.from_numpy(np.ascontiguousarray(a)).to(self.device)

    def iter_track(
        self,
        frames: np.ndarray,  # [T, H, W, 3] uint8
        depth: np.ndarray | None,  # [T, H, W] metres (0 = none); None: 2D only (depth 1 m)
        K: np.ndarray,  # [3, 3]
        query_frame: int = 0,
    ) -> Iterator[tuple[list[int], np.ndarray, np.ndarray, np.ndarray]]:
        """(targets, xy [b,H,W,2], depth [b,H,W], visible [b,H,W]) batch after batch, query frame first."""
        frames, depth, K = _check(frames, depth, K)
        T, H, W = frames.shape[:3]
        q = int(query_frame)
        if not 0 <= q < T:
            raise InputError(f"query_frame {q} outside 0..{T - 1}")
        grid = pixel_grid(H, W, np.float32)
        d_q = np.where(np.isfinite(depth[q]) & (depth[q] > 0), depth[q], 0).astype(np.float32)
        yield [q], grid[None].copy(), d_q[None].copy(), np.ones((1, H, W), bool)
        if T == 1:
            return
        sparse = self.sparse_tracks(frames, q)
        # Pad to a multiple of 8, and at least to the network's minimum size (small videos).
        ph = max((-H) % FACTOR, self.model.min_size - H)
        pw = max((-W) % FACTOR, self.model.min_size - W)

        def pad(x: torch.Tensor) -> torch.Tensor:  # [..., H, W] → padded by edge replication
            if not (ph or pw):
                return x
            shape = x.shape
            y = F.pad(x.reshape(-1, 1, H, W), (0, pw, 0, ph), mode="replicate")
            return y.reshape(*shape[:-2], H + ph, W + pw)

        def img(ts: list[int]) -> torch.Tensor:
            return pad(self._tensor(frames[ts]).permute(0, 3, 1, 2).float() / 255.0)

        grid_p = torch.from_numpy(pixel_grid(H + ph, W + pw, np.float32)).to(self.device)
        autocast = torch.autocast(self.device.type, dtype=self.dtype, enabled=self.dtype != torch.float32)
        with torch.inference_mode(), autocast:
            ref = self.model.encode_reference(img([q]), pad(self._tensor(depth[[q]])))
            targets = [t for t in range(T) if t != q]
            for s in range(0, len(targets), self.batch_size):
                ts = targets[s : s + self.batch_size]
                init = np.stack([nearest_dense(sparse, t, H, W) for t in ts])
                flow = pad(self._tensor(init - grid).permute(0, 3, 1, 2)).permute(0, 2, 3, 1)
                out = self.model(
                    ref,
                    torch.zeros(len(ts), dtype=torch.long, device=self.device),
                    img(ts),
                    pad(self._tensor(depth[ts])),
                    grid_p + flow,
                    iters=self.iters,
                )[-1]
                xy = out["xy"][:, :H, :W].float().cpu().numpy()
                dep = out["depth"][:, :H, :W].float().cpu().numpy()
                vis = (out["vis_logit"][:, :H, :W] > 0).cpu().numpy()
                inside = (xy[..., 0] >= 0) & (xy[..., 0] < W) & (xy[..., 1] >= 0) & (xy[..., 1] < H)
                yield ts, xy, dep, vis & inside

    def track(
        self,
        frames: np.ndarray,
        depth: np.ndarray | None,
        K: np.ndarray,
        query_frame: int = 0,
        progress=None,  # optional rich Progress
    ) -> Tracks:
        """Dense :class:`Tracks` of every pixel of ``query_frame``."""
        T, H, W = np.shape(frames)[:3]
        xy = np.empty((T, H, W, 2), np.float32)
        dep = np.empty((T, H, W), np.float32)
        vis = np.empty((T, H, W), bool)
        task = progress.add_task("track d3dpt", total=T) if progress is not None else None
        for ts, a, b, c in self.iter_track(frames, depth, K, query_frame):
            xy[ts], dep[ts], vis[ts] = a, b, c
            if task is not None:
                progress.update(task, advance=len(ts))
        return Tracks(
            xy=xy, depth=dep, visible=vis, query_frame=int(query_frame), K=np.asarray(K, np.float64)
        )


class D3DPTTracker:
    """The ``method="d3dpt"`` tracker of one video (:func:`gsdit.tracking.track`)."""

    def __init__(self, frames, depth, K, weights=None, device=None, **kw) -> None:
        self.frames, self.depth, self.K = _check(frames, depth, K)
        self.predictor = D3DPTPredictor.from_pretrained(weights, device=device, **kw)

    def track(self, query_frame: int = 0) -> Tracks:
        return self.predictor.track(self.frames, self.depth, self.K, query_frame)
