"""Dense 3D point tracking (D3D-PT) and its baselines.

``track(frames, depth, K, query_frame=0, method="d3dpt") -> Tracks`` is the entry point (DESIGN.md);
``method`` also takes the weight-free baselines ``"dis"`` and ``"init"`` (:mod:`gsdit.tracking.baselines`).
The PyTorch training dataset lives in :mod:`gsdit.tracking.dataset` (imported on demand: it needs torch).
"""

from gsdit.core.tracks import Tracks
from gsdit.io.tracks import load_tracks, save_tracks
from gsdit.tracking.api import (
    SparseTracks,
    available_methods,
    make_tracker,
    register_method,
    sample_tracks,
    track,
    track_queries,
)

__all__ = [
    "Tracks",
    "load_tracks",
    "save_tracks",
    "track",
    "track_queries",
    "make_tracker",
    "register_method",
    "available_methods",
    "sample_tracks",
    "SparseTracks",
]
