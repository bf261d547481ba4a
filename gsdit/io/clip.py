"""The in-memory video clip that every stage consumes."""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from gsdit.errors import InputError

__all__ = ["Clip"]


@dataclass(frozen=True)
class Clip:
    """A video with its camera (and, where known, depth, poses and object masks).

    ``depth_completed`` marks the pixels whose depth was filled in from their neighbours
    (:func:`gsdit.depth.complete_depth`) rather than measured or predicted.

    Shapes: T frames, H×W pixels. Conventions as in DESIGN.md: OpenCV camera axes, continuous pixel
    coordinates (pixel centres at +0.5), metric z-depth with 0/non-finite meaning "no measurement".

    Frozen: a stage that adds depth or poses makes a new clip with :meth:`with_` (``dataclasses.replace``),
    which runs the checks again, so every Clip in flight is a checked one.
    """

    frames: np.ndarray  # [T, H, W, 3] uint8
    fps: float
    K: np.ndarray  # [3, 3] float64 intrinsics of every frame
    c2w: np.ndarray | None = None  # [T, 4, 4] float64 camera-to-world, when the clip is posed
    depth: np.ndarray | None = None  # [T, H, W] float32 metres
    depth_completed: np.ndarray | None = None  # [T, H, W] bool: depth filled in, not measured
    masks: np.ndarray | None = None  # [T, H, W] bool object mask (for edits), or int32 object ids
    name: str = "clip"
    meta: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        f = self.frames
        if f.ndim != 4 or f.shape[-1] != 3 or f.dtype != np.uint8:
            raise InputError(f"frames must be uint8 [T,H,W,3], got {f.dtype} {tuple(f.shape)}")
        if f.shape[0] == 0:
            raise InputError("clip has no frames")
        object.__setattr__(self, "K", np.asarray(self.K, dtype=np.float64))
        if self.K.shape != (3, 3) or not np.all(np.isfinite(self.K)):
            raise InputError(f"K must be a finite 3x3 matrix, got shape {self.K.shape}")
        T, H, W = f.shape[:3]
        if self.c2w is not None:
            object.__setattr__(self, "c2w", np.asarray(self.c2w, dtype=np.float64))
            if self.c2w.shape != (T, 4, 4):
                raise InputError(f"c2w must be [{T},4,4] for {T} frames, got {self.c2w.shape}")
        if self.depth is not None:
            object.__setattr__(self, "depth", np.asarray(self.depth, dtype=np.float32))
            if self.depth.shape != (T, H, W):
                raise InputError(f"depth must be [{T},{H},{W}] to match the frames, got {self.depth.shape}")
        if self.depth_completed is not None:
            if self.depth is None:
                raise InputError("depth_completed needs the depth it describes")
            if self.depth_completed.shape != (T, H, W) or self.depth_completed.dtype != np.bool_:
                raise InputError(
                    f"depth_completed must be bool [{T},{H},{W}] to match the frames, got "
                    f"{self.depth_completed.dtype} {self.depth_completed.shape}"
                )
        if self.masks is not None and self.masks.shape != (T, H, W):
            raise InputError(f"masks must be [{T},{H},{W}] to match the frames, got {self.masks.shape}")

    def with_(self, **changes) -> Clip:
        """A checked copy with some fields replaced (``clip.with_(depth=d)``)."""
        return replace(self, **changes)

    @property
    def num_frames(self) -> int:
        return int(self.frames.shape[0])

    @property
    def height(self) -> int:
        return int(self.frames.shape[1])

    @property
    def width(self) -> int:
        return int(self.frames.shape[2])
