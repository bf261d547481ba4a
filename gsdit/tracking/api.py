"""The tracking entry point, ``gsdit.tracking.track``, and its registry of methods.

``track(frames, depth, K, query_frame=0, method="d3dpt") -> Tracks`` (DESIGN.md): dense tracks of every
pixel of the query frame. A method is a factory ``(frames, depth, K, **options) -> tracker`` whose
``tracker.track(query_frame)`` returns :class:`Tracks`; a tracker built once may be asked for several
query frames (the sparse benchmark queries of :func:`track_queries` reuse it). New methods are added with
:func:`register_method`.

Methods: ``"init"`` and ``"dis"`` (:mod:`gsdit.tracking.baselines`) and ``"d3dpt"``, the learned tracker
(:mod:`gsdit.tracking.predictor`; options ``weights``, ``device``, ``batch_size``, ``iters``); it raises
:class:`gsdit.errors.MethodUnavailable` when its weights are missing. ``depth`` may be
None for the baselines (2D-only benchmarks): the tracks then carry a depth of 1 m.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from gsdit.core.tracks import Tracks
from gsdit.errors import InputError
from gsdit.tracking.baselines import DISTracker, InitTracker, sample_bilinear

__all__ = [
    "DenseTracker",
    "SparseTracks",
    "available_methods",
    "make_tracker",
    "register_method",
    "sample_tracks",
    "track",
    "track_queries",
]


class DenseTracker(Protocol):
    def track(self, query_frame: int) -> Tracks: ...


@dataclass(frozen=True)
class _Method:
    factory: Callable[..., DenseTracker]
    description: str


_METHODS: dict[str, _Method] = {}


def register_method(name: str, factory: Callable[..., DenseTracker], description: str = "") -> None:
    """Make ``method=name`` build trackers with ``factory(frames, depth, K, **options)``."""
    _METHODS[name] = _Method(factory, description)


def available_methods() -> dict[str, str]:
    """Method name -> one-line description."""
    return {k: m.description for k, m in _METHODS.items()}


def _d3dpt(frames, depth, K, **options) -> DenseTracker:
    from gsdit.tracking.predictor import D3DPTTracker  # lazy: the learned tracker needs torch

    return D3DPTTracker(frames, depth, K, **options)


register_method("init", InitTracker, "zero motion, query-frame depth, always visible (the floor)")
register_method("dis", DISTracker, "chained OpenCV DIS flow (MEDIUM) with a forward-backward check")
register_method("d3dpt", _d3dpt, "D3D-PT dense 3D point tracker (shipped weights: weights/d3dpt-cpu-small)")


def make_tracker(
    method: str,
    frames: np.ndarray,  # [T, H, W, 3] uint8
    depth: np.ndarray | None,  # [T, H, W] float32 metres
    K: np.ndarray,  # [3, 3]
    **options: Any,
) -> DenseTracker:
    """A tracker of ``method`` for one video (see :func:`track`)."""
    if method not in _METHODS:
        raise InputError(f"unknown tracking method {method!r}; choose one of {', '.join(_METHODS)}")
    return _METHODS[method].factory(frames, depth, K, **options)


def _check_query_frame(query_frame: int, T: int) -> int:
    if isinstance(query_frame, bool) or not isinstance(query_frame, int | np.integer):
        raise InputError(f"query_frame must be an integer frame index, got {query_frame!r}")
    if not 0 <= int(query_frame) < T:
        raise InputError(f"query_frame {query_frame} outside 0..{T - 1}")
    return int(query_frame)


def track(
    frames: np.ndarray,  # [T, H, W, 3] uint8
    depth: np.ndarray | None,  # [T, H, W] float32 metres (0 / non-finite = no measurement)
    K: np.ndarray,  # [3, 3]
    query_frame: int = 0,
    method: str = "d3dpt",
    **options: Any,
) -> Tracks:
    """Dense tracks of every pixel of ``query_frame``: ``xy`` [T,H,W,2], ``depth`` [T,H,W], ``visible``."""
    T = int(np.shape(frames)[0]) if np.ndim(frames) >= 1 else 0
    q = _check_query_frame(query_frame, max(T, 1))
    return make_tracker(method, frames, depth, K, **options).track(q)


@dataclass
class SparseTracks:
    """Tracks of N query points (each with its own query frame), track-major like the TAP-Vid arrays."""

    xy: np.ndarray  # [N, T, 2] continuous pixels
    depth: np.ndarray  # [N, T] metres
    visible: np.ndarray  # [N, T] bool


def sample_tracks(
    tracks: Tracks,
    query_xy: np.ndarray,  # [N, 2] continuous positions in the query frame
) -> SparseTracks:
    """Tracks of arbitrary query-frame points from dense tracks.

    A query at a pixel centre takes that pixel's track exactly. Elsewhere the displacement xy_t − grid is
    sampled bilinearly (non-finite displacements count as 0) and added to the query point, so a
    zero-motion field returns the query point exactly; depth and visibility come from the pixel
    containing the query.
    """
    T, H, W = tracks.shape
    qxy = np.asarray(query_xy, dtype=np.float32).reshape(-1, 2)
    grid = np.stack(np.meshgrid(np.arange(W) + 0.5, np.arange(H) + 0.5), axis=-1).astype(np.float32)
    centre = np.all(np.abs(qxy - (np.floor(qxy) + 0.5)) < 1e-4, axis=-1)
    j = np.clip(np.floor(qxy[:, 0]).astype(np.int64), 0, W - 1)
    i = np.clip(np.floor(qxy[:, 1]).astype(np.int64), 0, H - 1)
    xy = np.empty((qxy.shape[0], T, 2), np.float32)
    for t in range(T):
        disp = np.nan_to_num(tracks.xy[t] - grid, nan=0.0, posinf=0.0, neginf=0.0)
        xy[:, t] = np.where(centre[:, None], tracks.xy[t, i, j], qxy + sample_bilinear(disp, qxy))
    depth = tracks.depth[:, i, j].T.copy()
    visible = tracks.visible[:, i, j].T.copy()
    return SparseTracks(xy=xy, depth=depth, visible=visible)


def track_queries(
    frames: np.ndarray,  # [T, H, W, 3] uint8
    depth: np.ndarray | None,  # [T, H, W]
    K: np.ndarray,  # [3, 3]
    query_t: np.ndarray,  # [N] int query frame of each point
    query_xy: np.ndarray,  # [N, 2] continuous position in its query frame
    method: str,
    **options: Any,
) -> SparseTracks:
    """Sparse benchmark queries (TAP-Vid style): one dense tracking run per distinct query frame."""
    qt = np.asarray(query_t).astype(np.int64).reshape(-1)
    qxy = np.asarray(query_xy, dtype=np.float64).reshape(-1, 2)
    if qt.shape[0] != qxy.shape[0]:
        raise InputError(f"query_t has {qt.shape[0]} entries but query_xy has {qxy.shape[0]}")
    T = int(np.shape(frames)[0])
    tracker = make_tracker(method, frames, depth, K, **options)
    N = qt.shape[0]
    out = SparseTracks(
        xy=np.empty((N, T, 2), np.float32), depth=np.empty((N, T), np.float32), visible=np.empty((N, T), bool)
    )
    for q in np.unique(qt):
        sel = np.flatnonzero(qt == q)
        s = sample_tracks(tracker.track(_check_query_frame(int(q), T)), qxy[sel])
        out.xy[sel], out.depth[sel], out.visible[sel] = s.xy, s.depth, s.visible
    return out
