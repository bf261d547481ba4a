"""Spatial preprocessing shared by frames, depth maps, masks and intrinsics.

The paper runs at 320×512 (H×W): each clip is resized so that it *covers* the target size with its aspect
ratio kept, then centre-cropped to exactly that size (``mode="crop"``, the default). ``mode="resize"``
stretches to the size without keeping the aspect ratio; ``mode="pad"`` fits the clip inside the size and pads
it symmetrically with zeros (black, no depth, no mask).

A :class:`Geometry` describes the operation once — resize to ``scaled_hw``, then take the window of size
``out_hw`` whose top-left corner is ``offset = (y0, x0)`` in the resized image (negative offsets pad) — and
applies it to every kind of per-pixel data so that they stay registered:

- colour frames: area averaging when shrinking (``cv2.INTER_AREA``), bilinear when enlarging;
- depth maps and masks: nearest neighbour with pixel-centre alignment, so depth is never blurred across
  object edges (an average of a foreground and a background depth is a point floating in the air) and masks
  stay binary / keep their integer ids;
- intrinsics: continuous pixel coordinates (pixel centres at +0.5, DESIGN.md) make the resize a pure scale,
  ``x' = sx·x``, ``y' = sy·y``, and the crop a pure shift, ``x'' = x' − x0``, so
  ``K' = [[sx·fx, 0, sx·cx − x0], [0, sy·fy, sy·cy − y0], [0, 0, 1]]``.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import cv2
import numpy as np

from gsdit.errors import InputError

__all__ = ["RESIZE_MODES", "Geometry", "preprocess_geometry", "parse_size"]

RESIZE_MODES = ("crop", "resize", "pad")


def parse_size(size: tuple[int, int] | list[int] | str | None) -> tuple[int, int] | None:
    """Parse a target size given as ``(H, W)`` or as the string ``"HxW"`` (e.g. ``"320x512"``)."""
    if size is None:
        return None
    if isinstance(size, str):
        parts = size.lower().replace("×", "x").split("x")
        if len(parts) != 2 or not all(p.strip().isdigit() for p in parts):
            raise InputError(f"size must be HxW (e.g. 320x512), got {size!r}")
        size = (int(parts[0]), int(parts[1]))
    try:
        h, w = (int(v) for v in size)
    except (TypeError, ValueError):
        raise InputError(f"size must be (H, W), got {size!r}") from None
    if h < 1 or w < 1:
        raise InputError(f"size must be positive, got {h}x{w}")
    return h, w


@dataclass(frozen=True)
class Geometry:
    """Resize ``src_hw`` → ``scaled_hw``, then take the ``out_hw`` window at ``offset`` (y0, x0).

    All sizes are (H, W). ``offset`` may be negative (padding, ``mode="pad"``).
    """

    src_hw: tuple[int, int]
    scaled_hw: tuple[int, int]
    offset: tuple[int, int]
    out_hw: tuple[int, int]
    mode: str = "crop"

    # -- description -------------------------------------------------------------------------------------
    @property
    def scale(self) -> tuple[float, float]:
        """Per-axis scale factors (sx, sy) from source to resized pixels."""
        return self.scaled_hw[1] / self.src_hw[1], self.scaled_hw[0] / self.src_hw[0]

    @property
    def is_identity(self) -> bool:
        return self.src_hw == self.scaled_hw == self.out_hw and self.offset == (0, 0)

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> Geometry:
        return cls(
            src_hw=tuple(d["src_hw"]),
            scaled_hw=tuple(d["scaled_hw"]),
            offset=tuple(d["offset"]),
            out_hw=tuple(d["out_hw"]),
            mode=d.get("mode", "crop"),
        )

    # -- points and cameras ------------------------------------------------------------------------------
    def apply_points(self, xy: np.ndarray) -> np.ndarray:
        """Map continuous source pixel coordinates ``xy`` [..., 2] (x, y) to output coordinates."""
        sx, sy = self.scale
        xy = np.asarray(xy, dtype=np.float64)
        return np.stack([xy[..., 0] * sx - self.offset[1], xy[..., 1] * sy - self.offset[0]], axis=-1)

    def apply_K(self, K: np.ndarray) -> np.ndarray:
        """Intrinsics of the output image, K [3, 3] (or [T, 3, 3]) of the source image."""
        sx, sy = self.scale
        K = np.array(K, dtype=np.float64, copy=True)
        K[..., 0, :] *= sx
        K[..., 1, :] *= sy
        K[..., 0, 2] -= self.offset[1]
        K[..., 1, 2] -= self.offset[0]
        K[..., 2, :] = (0.0, 0.0, 1.0)
        return K

    # -- images ------------------------------------------------------------------------------------------
    def _check(self, a: np.ndarray) -> None:
        if tuple(a.shape[1:3]) != tuple(self.src_hw):
            raise InputError(
                f"data of size {a.shape[2]}x{a.shape[1]} does not match the source size "
                f"{self.src_hw[1]}x{self.src_hw[0]}"
            )

    def _window(self, a: np.ndarray, fill: float | int | bool = 0) -> np.ndarray:
        """Take the ``out_hw`` window at ``offset`` from the resized stack ``a`` [T, Hs, Ws, ...]."""
        (y0, x0), (H, W), (Hs, Ws) = self.offset, self.out_hw, self.scaled_hw
        if y0 >= 0 and x0 >= 0 and y0 + H <= Hs and x0 + W <= Ws:
            return np.ascontiguousarray(a[:, y0 : y0 + H, x0 : x0 + W])
        out = np.full((a.shape[0], H, W, *a.shape[3:]), fill, dtype=a.dtype)
        ys, xs = max(y0, 0), max(x0, 0)
        ye, xe = min(y0 + H, Hs), min(x0 + W, Ws)
        out[:, ys - y0 : ye - y0, xs - x0 : xe - x0] = a[:, ys:ye, xs:xe]
        return out

    def apply_frames(self, frames: np.ndarray) -> np.ndarray:
        """Colour frames [T, H0, W0, C] (any dtype cv2 resizes) → [T, H, W, C]."""
        self._check(frames)
        if self.is_identity:
            return frames
        (Hs, Ws), (H0, W0) = self.scaled_hw, self.src_hw
        if (Hs, Ws) != (H0, W0):
            interp = cv2.INTER_AREA if Hs <= H0 and Ws <= W0 else cv2.INTER_LINEAR
            resized = np.empty((frames.shape[0], Hs, Ws, *frames.shape[3:]), dtype=frames.dtype)
            for t, f in enumerate(frames):
                r = cv2.resize(f, (Ws, Hs), interpolation=interp)
                resized[t] = r.reshape(resized.shape[1:])
        else:
            resized = frames
        return self._window(resized, 0)

    def nearest_index(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Source row/column of every output row/column (nearest, pixel centres), and their validity."""
        (y0, x0), (H, W) = self.offset, self.out_hw
        sx, sy = self.scale
        # output pixel centre (j + 0.5) sits at resized coordinate j + x0 + 0.5, i.e. source (j + x0 + 0.5)/sx
        rows = np.floor((np.arange(H) + y0 + 0.5) / sy).astype(np.int64)
        cols = np.floor((np.arange(W) + x0 + 0.5) / sx).astype(np.int64)
        vr = (np.arange(H) + y0 >= 0) & (np.arange(H) + y0 < self.scaled_hw[0])  # False in the padding
        vc = (np.arange(W) + x0 >= 0) & (np.arange(W) + x0 < self.scaled_hw[1])
        return np.clip(rows, 0, self.src_hw[0] - 1), np.clip(cols, 0, self.src_hw[1] - 1), vr, vc

    def apply_nearest(self, a: np.ndarray, fill: float | int | bool = 0) -> np.ndarray:
        """Depth or masks [T, H0, W0, ...] → [T, H, W, ...] by nearest neighbour (never blends values)."""
        self._check(a)
        if self.is_identity:
            return a
        rows, cols, vr, vc = self.nearest_index()
        out = a[:, rows][:, :, cols]
        if not (vr.all() and vc.all()):
            out = out.copy()
            out[:, ~vr] = fill
            out[:, :, ~vc] = fill
        return np.ascontiguousarray(out)

    def apply_depth(self, depth: np.ndarray) -> np.ndarray:
        """Depth [T, H0, W0] metres → [T, H, W]; padding gets 0 (no measurement)."""
        return self.apply_nearest(depth, 0)

    def apply_masks(self, masks: np.ndarray) -> np.ndarray:
        """Masks [T, H0, W0] (bool or integer ids) → [T, H, W]; padding gets False / 0."""
        return self.apply_nearest(masks, 0)


def preprocess_geometry(
    src_hw: tuple[int, int], size: tuple[int, int] | str | None, mode: str = "crop"
) -> Geometry:
    """The resize/crop that brings an image of size ``src_hw`` (H0, W0) to ``size`` (H, W).

    ``mode="crop"`` (the paper's preprocessing): scale by ``max(H/H0, W/W0)`` so the image covers the target,
    then centre-crop. ``"resize"``: per-axis scale to exactly (H, W). ``"pad"``: scale by ``min(...)`` so the
    image fits inside, then pad symmetrically. ``size=None`` is the identity.
    """
    H0, W0 = (int(v) for v in src_hw)
    if H0 < 1 or W0 < 1:
        raise InputError(f"source size must be positive, got {W0}x{H0}")
    if mode not in RESIZE_MODES:
        raise InputError(f"resize mode must be one of {', '.join(RESIZE_MODES)}, got {mode!r}")
    size = parse_size(size)
    if size is None:
        return Geometry((H0, W0), (H0, W0), (0, 0), (H0, W0), mode)
    H, W = size
    if mode == "resize":
        return Geometry((H0, W0), (H, W), (0, 0), (H, W), mode)
    s = max(H / H0, W / W0) if mode == "crop" else min(H / H0, W / W0)
    Hs, Ws = max(1, round(H0 * s)), max(1, round(W0 * s))
    if mode == "crop":
        Hs, Ws = max(Hs, H), max(Ws, W)  # rounding must never leave the window uncovered
        return Geometry((H0, W0), (Hs, Ws), ((Hs - H) // 2, (Ws - W) // 2), (H, W), mode)
    Hs, Ws = min(Hs, H), min(Ws, W)
    return Geometry((H0, W0), (Hs, Ws), (-((H - Hs) // 2), -((W - Ws) // 2)), (H, W), mode)
