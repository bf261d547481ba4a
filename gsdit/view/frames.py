"""Look-through frames: a bounded cache of rendered frames and the order in which idle time pre-renders them.

A look-through image is a pure function of the field (fixed for a page), the camera pose relative to the
source camera, the intrinsics and the source time, so the cache is keyed by exactly those numbers: the
same camera at the same time is the same image whichever dropdown entry produced it, a moved viewer camera
or an edited designed path is a new key, and nothing needs invalidating. While the page is idle (no request
waiting, no render job), :class:`~gsdit.view.app.ViewerApp` renders the selected camera's other frames in
:func:`prefetch_order`, nearest the current time first, one frame at a time, so scrubbing the "Time" slider
or playing shows cached frames: the page gets them in the time of PNG coding and the websocket, not of the
rasterizer.
"""

from __future__ import annotations

import threading
from collections import OrderedDict

import numpy as np

__all__ = ["CACHE_MB", "FrameCache", "frame_key", "prefetch_order"]

CACHE_MB = 512
"""Default bound of the look-through cache (MiB): ~1,000 frames at 320x512."""


def frame_key(rel: np.ndarray, K: np.ndarray, time: float) -> bytes:
    """The cache key of one look-through frame: camera-from-source [4, 4], intrinsics [3, 3], source time."""
    return (
        np.ascontiguousarray(rel, np.float64).tobytes()
        + np.ascontiguousarray(K, np.float64).tobytes()
        + np.float64(time).tobytes()
    )


class FrameCache:
    """Least-recently-used images up to ``max_bytes`` (thread-safe); ``max_bytes=0`` keeps nothing."""

    def __init__(self, max_bytes: int = CACHE_MB << 20) -> None:
        if max_bytes < 0:
            raise ValueError(f"max_bytes must be >= 0, got {max_bytes}")
        self.max_bytes = int(max_bytes)
        self.nbytes = 0
        self._items: OrderedDict[bytes, np.ndarray] = OrderedDict()
        self._lock = threading.Lock()

    def __len__(self) -> int:
        return len(self._items)

    def __contains__(self, key: bytes) -> bool:
        with self._lock:
            return key in self._items

    def get(self, key: bytes) -> np.ndarray | None:
        with self._lock:
            img = self._items.get(key)
            if img is not None:
                self._items.move_to_end(key)
            return img

    def put(self, key: bytes, img: np.ndarray) -> None:
        if img.nbytes > self.max_bytes:
            return
        img = img.copy()
        img.setflags(write=False)  # a cached frame is shared: nobody may draw into it
        with self._lock:
            old = self._items.pop(key, None)
            if old is not None:
                self.nbytes -= old.nbytes
            self._items[key] = img
            self.nbytes += img.nbytes
            while self.nbytes > self.max_bytes:
                _, dropped = self._items.popitem(last=False)
                self.nbytes -= dropped.nbytes

    def clear(self) -> None:
        with self._lock:
            self._items.clear()
            self.nbytes = 0


def prefetch_order(t: int, num_frames: int) -> list[int]:
    """Every frame but ``t``, nearest first and forward before backward: t+1, t-1, t+2, t-2, …"""
    out = []
    for d in range(1, num_frames):
        out += [f for f in (t + d, t - d) if 0 <= f < num_frames]
    return out
