"""Dense tracks of every query-frame pixel, and the ``tracks.npz`` file format (DESIGN.md)."""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

from gsdit.errors import InputError
from gsdit.io.atomic import atomic_path
from gsdit.io.npz import read_npz

__all__ = ["Tracks", "save_tracks", "load_tracks"]


@dataclass
class Tracks:
    """Where each pixel of the query frame is in every frame t.

    ``xy[t, i, j]`` is the continuous image position in frame t of the query-frame pixel (row i,
    column j), ``depth[t, i, j]`` its camera-t z in metres, ``visible[t, i, j]`` whether it is seen.
    """

    xy: np.ndarray  # [T, H, W, 2] float32
    depth: np.ndarray  # [T, H, W] float32
    visible: np.ndarray  # [T, H, W] bool
    query_frame: int = 0
    K: np.ndarray | None = None  # [3, 3] or [T, 3, 3]

    def __post_init__(self) -> None:
        self.xy = np.asarray(self.xy, dtype=np.float32)
        self.depth = np.asarray(self.depth, dtype=np.float32)
        self.visible = np.asarray(self.visible, dtype=bool)
        if self.xy.ndim != 4 or self.xy.shape[-1] != 2:
            raise InputError(f"tracks xy must be [T,H,W,2], got {self.xy.shape}")
        if self.depth.shape != self.xy.shape[:3] or self.visible.shape != self.xy.shape[:3]:
            raise InputError(
                f"tracks depth {self.depth.shape} and visible {self.visible.shape} must be "
                f"{self.xy.shape[:3]}"
            )
        T = self.xy.shape[0]
        if not 0 <= int(self.query_frame) < T:
            raise InputError(f"query_frame {self.query_frame} outside 0..{T - 1}")
        self.query_frame = int(self.query_frame)
        if self.K is not None:
            self.K = np.asarray(self.K, dtype=np.float64)
            if self.K.shape not in ((3, 3), (T, 3, 3)):
                raise InputError(f"tracks K must be [3,3] or [{T},3,3], got {self.K.shape}")

    @property
    def shape(self) -> tuple[int, int, int]:
        """(T, H, W)."""
        return tuple(int(s) for s in self.xy.shape[:3])

    def K_at(self, t: int) -> np.ndarray:
        if self.K is None:
            raise InputError("tracks carry no intrinsics K")
        return self.K if self.K.ndim == 2 else self.K[t]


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
