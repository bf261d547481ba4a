"""The ``tracks.npz`` file format (DESIGN.md) of :class:`gsdit.core.tracks.Tracks`."""

from __future__ import annotations

import os

import numpy as np

from gsdit.core.tracks import Tracks
from gsdit.io.atomic import atomic_path
from gsdit.io.npz import read_npz

__all__ = ["save_tracks", "load_tracks"]


def save_tracks(tracks: Tracks, path: str | os.PathLike) -> None:
    """Write ``tracks.npz`` atomically."""
    arrays = dict(
        xy=tracks.xy.astype(np.float32),
        depth=tracks.depth.astype(np.float32),
        visible=tracks.visible.astype(bool),
        query_frame=np.int64(tracks.query_frame),
    )
    if tracks.K is not None:
        arrays["K"] = tracks.K.astype(np.float64)
    with atomic_path(path) as tmp:
        np.savez_compressed(tmp, **arrays)


def load_tracks(path: str | os.PathLike) -> Tracks:
    """Read ``tracks.npz``; a missing key or a wrong shape raises :class:`InputError`."""
    z = read_npz(path, {"xy", "depth", "visible"}, "tracks.npz")
    return Tracks(
        xy=z["xy"],
        depth=z["depth"],
        visible=z["visible"],
        query_frame=int(z["query_frame"]) if "query_frame" in z else 0,
        K=z.get("K"),
    )
