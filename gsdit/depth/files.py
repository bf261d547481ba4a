"""Depth from files, registered with a clip's frames.

Formats (depth is metric z, 0 = no measurement, DESIGN.md):

- a folder of 16-bit PNG depth maps, one per frame, matched to the clip's frames by the numbers in their
  names (:mod:`gsdit.io.frames`: a missing file is an error naming the frame; ``pattern`` picks them in a
  mixed folder, default ``"*.png"``); value × ``scale`` = metres, ``scale`` defaulting to 0.001
  (millimetres, the Kinect / 7-Scenes / TUM-style convention); 0 stays 0;
- ``.npy`` [T, H, W] or ``.npz`` (key ``"depth"``, or its only array) in metres, times ``scale`` if given.

Registration (:func:`register_depth`) makes file depth line up with the clip:

- **frames**: depth with as many frames as the clip is taken as already selected; depth covering the
  source video (more frames than the highest source index used) is indexed with the clip's source frame
  indices (``clip.meta["frame_indices"]``, i.e. the same start/stride/max_frames as the video);
- **space**: depth at the clip's size is used as is; depth at the *source* video's size gets the clip's own
  resize/crop (``clip.meta["geometry"]``); depth at another size with the clip's aspect ratio is resized
  (nearest neighbour, logged); depth with the source's aspect ratio is resized to the source size, then
  gets the clip's resize/crop; anything else is an error naming both shapes.

Every selected frame must hold some valid depth: a frame of only NaN, inf or 0 is an error naming it.
"""

from __future__ import annotations

import logging
import os
import zipfile
import zlib
from collections.abc import Sequence
from pathlib import Path

import cv2
import numpy as np

from gsdit.depth.scale import clean_depth
from gsdit.errors import InputError
from gsdit.io.atomic import atomic_dir, atomic_path
from gsdit.io.frames import list_frames
from gsdit.io.preprocess import Geometry

__all__ = [
    "PNG_DEPTH_SCALE",
    "read_depth_array",
    "read_depth_folder",
    "read_depth_files",
    "check_depth_frames",
    "select_depth_frames",
    "register_depth",
    "save_depth",
    "check_scale",
]

log = logging.getLogger(__name__)

PNG_DEPTH_SCALE = 0.001  # metres per unit of a 16-bit depth PNG: millimetres


def select_depth_frames(
    depth_shape: tuple[int, ...],  # (T_d, h, w) of the depth source
    clip_shape: tuple[int, int, int],  # (T, H, W) of the clip
    indices: Sequence[int] | None,  # source frame index of each clip frame
    name: str,
) -> list[int]:
    """Which depth frames correspond to the clip's frames (module docstring); an InputError if none fit."""
    n, T = int(depth_shape[0]), int(clip_shape[0])
    if n == T:
        return list(range(n))
    clip = "x".join(str(int(v)) for v in clip_shape)
    shapes = f"depth {name} has shape {tuple(int(v) for v in depth_shape)}, the clip is {clip}"
    if indices is None:
        raise InputError(shapes)
    indices = [int(i) for i in indices]
    if len(indices) != T:
        raise InputError(f"{len(indices)} frame indices given for a clip of {T} frames")
    if n > max(indices):
        return indices
    raise InputError(
        f"{shapes} (source frames {indices[0]}..{indices[-1]}: "
        f"need {T} depth frames or more than {max(indices)})"
    )


def read_depth_array(path: str | os.PathLike, scale: float | None = None) -> np.ndarray:
    """The [T, H, W] (or [H, W]) array of a .npy / .npz depth file, times ``scale`` (default 1: metres)."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"depth file {path} does not exist")
    try:
        if path.suffix.lower() == ".npy":
            arr = np.load(path, mmap_mode="r", allow_pickle=False)
        elif path.suffix.lower() == ".npz":
            with np.load(path, allow_pickle=False) as z:
                keys = list(z.keys())
                if "depth" in keys:
                    arr = z["depth"]
                elif len(keys) == 1:
                    arr = z[keys[0]]
                else:
                    raise InputError(
                        f"depth file {path.name} has no 'depth' array (arrays: {', '.join(keys)})"
                    )
        else:
            raise InputError(f"unsupported depth file {path.name} (expected .npy, .npz or a folder of PNGs)")
    except InputError:
        raise
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, zlib.error) as e:
        msg = str(e).splitlines()[0] if str(e) else type(e).__name__
        raise InputError(f"cannot read depth file {path}: {msg}") from None
    if arr.ndim == 2:
        arr = arr[None]
    if arr.ndim != 3 or not (np.issubdtype(arr.dtype, np.floating) or np.issubdtype(arr.dtype, np.integer)):
        raise InputError(f"depth {path.name} must be a numeric [T,H,W] array, got {arr.dtype} {arr.shape}")
    return arr if scale is None else arr * np.float32(check_scale(scale))


def check_scale(scale: float) -> float:
    """A positive finite depth scale (metres per stored unit)."""
    scale = float(scale)
    if not np.isfinite(scale) or scale <= 0:
        raise InputError(f"depth scale must be positive, got {scale}")
    return scale


def read_depth_folder(
    folder: str | os.PathLike,
    indices: Sequence[int] | None = None,
    scale: float | None = None,
    pattern: str | None = "*.png",
) -> np.ndarray:
    """Depth [len(indices), H, W] float32 metres from the 16-bit PNGs of ``folder`` (all when indices=None).

    ``indices`` are positions in the folder's natural order; :func:`gsdit.depth.load_depth` matches a
    clip's frames by number instead (:mod:`gsdit.io.frames`). ``scale`` is metres per unit (default 0.001,
    millimetres). 8-bit PNGs are refused unless ``scale`` is given (they are usually visualisations).
    """
    files = list_frames(folder, pattern, extensions=(".png",))
    if indices is None:
        indices = range(len(files))
    for i in indices:
        if not 0 <= i < len(files):
            raise InputError(f"depth frame {i} is out of range for {folder} ({len(files)} files)")
    if not indices:
        raise InputError(f"no depth frames selected from {folder}")
    return read_depth_files([files[i] for i in indices], scale=scale)


def read_depth_files(files: Sequence[Path], scale: float | None = None) -> np.ndarray:
    """Depth [len(files), H, W] float32 metres from 16-bit PNGs (``scale``: see :func:`read_depth_folder`)."""
    scale = None if scale is None else check_scale(scale)
    depth = None
    for k, f in enumerate(files):
        img = cv2.imread(str(f), cv2.IMREAD_UNCHANGED)
        if img is None:
            raise InputError(f"cannot read depth image {f}")
        if img.ndim != 2:
            raise InputError(f"depth image {f} has {img.shape[2]} channels, expected 1")
        if img.dtype == np.uint8 and scale is None:
            raise InputError(f"depth image {f} is 8-bit; expected 16-bit depth (or pass a scale)")
        if img.dtype not in (np.uint8, np.uint16):
            raise InputError(f"depth image {f} is {img.dtype}; expected 16-bit integers")
        if depth is None:
            depth = np.empty((len(files), *img.shape), dtype=np.float32)
        elif img.shape != depth.shape[1:]:
            raise InputError(
                f"depth image {f.name} is {img.shape[1]}x{img.shape[0]}, the first depth image "
                f"{Path(files[0]).name} is {depth.shape[2]}x{depth.shape[1]}"
            )
        depth[k] = img
    if depth is None:
        raise InputError("no depth frames selected")
    return depth * np.float32(PNG_DEPTH_SCALE if scale is None else scale)


def check_depth_frames(depth: np.ndarray, name: str) -> None:
    """Every frame has some valid depth (finite, > 0): a frame of only NaN/0 is a broken file, not data."""
    valid = np.isfinite(depth) & (depth > 0)
    empty = np.flatnonzero(~valid.reshape(len(depth), -1).any(axis=1))
    if empty.size:
        more = f" ({empty.size} frames)" if empty.size > 1 else ""
        raise InputError(f"depth {name}: frame {int(empty[0])} has no valid depth (all NaN, inf or 0){more}")


def _resize_nearest(depth: np.ndarray, hw: tuple[int, int]) -> np.ndarray:
    """Nearest-neighbour resize [T, h, w] → [T, H, W] with pixel-centre alignment (never blends depths)."""
    T, h, w = depth.shape
    H, W = hw
    rows = np.minimum(((np.arange(H) + 0.5) * h / H).astype(np.int64), h - 1)
    cols = np.minimum(((np.arange(W) + 0.5) * w / W).astype(np.int64), w - 1)
    return np.ascontiguousarray(depth[:, rows][:, :, cols])


def register_depth(
    depth: np.ndarray,  # [T_d, h, w] metres (all of a file, or already selected)
    *,
    num_frames: int,
    size: tuple[int, int],  # (H, W) of the clip
    indices: Sequence[int] | None = None,  # source frame index of each clip frame
    geometry: Geometry | None = None,  # the clip's preprocessing of the source frames
    name: str = "depth",
    frames_selected: bool = False,  # True: depth rows are already the selected frames
) -> np.ndarray:  # [T, H, W] float32 metres, 0 = no measurement
    """Bring file depth onto the clip's frames and pixels (module docstring), cleaning invalid values."""
    H, W = size
    if not frames_selected:
        sel = select_depth_frames(depth.shape, (num_frames, H, W), indices, name)
        depth = np.asarray(depth[sel] if sel != list(range(depth.shape[0])) else depth)
    elif depth.shape[0] != num_frames:
        raise InputError(f"depth {name} has {depth.shape[0]} frames, the clip has {num_frames}")
    h, w = depth.shape[1:]
    check_depth_frames(depth, name)
    depth = clean_depth(depth)
    if (h, w) == (H, W):
        return depth
    if geometry is not None and (h, w) == tuple(geometry.src_hw):
        log.info("depth %s is at the source size %dx%d: applying the clip's %s", name, w, h, geometry.mode)
        return geometry.apply_depth(depth)
    if abs(h / w - H / W) <= 0.01 * (H / W):
        log.info("resizing depth %s from %dx%d to %dx%d (nearest neighbour)", name, w, h, W, H)
        return _resize_nearest(depth, (H, W))
    if geometry is not None and abs(h / w - geometry.src_hw[0] / geometry.src_hw[1]) <= 0.01 * (h / w):
        H0, W0 = geometry.src_hw
        msg = "depth %s (%dx%d) has the source's aspect: resizing to %dx%d (nearest), then the clip's %s"
        log.info(msg, name, w, h, W0, H0, geometry.mode)
        return geometry.apply_depth(_resize_nearest(depth, (H0, W0)))
    raise InputError(f"depth {name} has shape {(num_frames, h, w)}, the clip is {num_frames}x{H}x{W}")


def save_depth(path: str | os.PathLike, depth: np.ndarray, scale: float = PNG_DEPTH_SCALE) -> Path:
    """Write depth [T, H, W] metres atomically: ``.npy``, ``.npz`` (key ``depth``) or a folder of 16-bit PNGs.

    PNG values are ``round(depth / scale)`` (default millimetres), clipped to 1..65535 where measured and 0
    where not, so a round trip keeps "no measurement" and loses at most scale/2 of precision.
    """
    path = Path(path)
    depth = clean_depth(depth)
    if depth.ndim != 3:
        raise InputError(f"depth must be [T,H,W], got shape {depth.shape}")
    suffix = path.suffix.lower()
    if suffix == ".npy":
        with atomic_path(path) as tmp:
            np.save(tmp, depth)
    elif suffix == ".npz":
        with atomic_path(path) as tmp:
            np.savez_compressed(tmp, depth=depth)
    elif suffix == "":
        scale = check_scale(scale)
        q = np.where(depth > 0, np.clip(np.round(depth / scale), 1, 65535), 0).astype(np.uint16)
        with atomic_dir(path) as tmp:
            for t, d in enumerate(q):
                if not cv2.imwrite(str(tmp / f"{t:05d}.png"), d):
                    raise InputError(f"cannot write {path}: the PNG writer failed on {t:05d}.png")
    else:
        raise InputError(f"depth output {path.name} must be .npy, .npz or a folder (no suffix)")
    log.debug("wrote depth %s to %s", depth.shape, path)
    return path
