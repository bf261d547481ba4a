"""Dense tracks of every query-frame pixel: the value type (its file format is :mod:`gsdit.io.tracks`)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gsdit.errors import InputError

__all__ = ["Tracks"]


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
