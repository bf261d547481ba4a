"""Folders of image frames: listing in natural order, frame selection, reading, PNG writing, mask folders.

A frame folder holds one image per frame (``.jpg``, ``.jpeg``, ``.png``), ordered by the numbers in the file
names (natural order: ``frame2.png`` before ``frame10.png``). A glob ``pattern`` picks one kind of file out of
a mixed folder, e.g. ``"*.color.jpg"`` in a 7-Scenes sequence where depth and poses sit beside the colour.

Frame selection is the same everywhere (video files, frame folders, depth folders, mask folders): source
frames ``start, start + stride, start + 2·stride, ...``, at most ``max_frames`` of them.

Frame-indexed folders (depth PNGs, object masks) are matched to the clip's frames by number, so that a
missing file is an error and never shifts every later frame by one:

1. A file's *number* is the last run of digits in its name without the extension (``00012.png`` → 12,
   ``frame-000012.depth.png`` → 12). A folder is *numbered* when every file has a number and no two share
   one.
2. Every clip frame has a source frame number: its position in a video (0, 1, 2, ...); in a numbered frame
   folder the number of its file, otherwise its position. :func:`gsdit.io.load_clip` records them in
   ``clip.meta["frame_numbers"]`` and the source's first number in ``clip.meta["first_frame_number"]``.
3. A numbered depth/mask folder numbered from the same first number as the source gives each clip frame
   the file with the frame's number (a folder for the whole video serves any selection of it).
4. Otherwise a folder with exactly one file per clip frame, numbered 0, 1, ..., T−1 (as ``gsdit depth``
   and :func:`write_frames` write them) or not numbered at all, is the clip's own and is taken in order.
5. Anything else is an error naming the first clip frame without a file (or the two first numbers when the
   folder counts from elsewhere, e.g. 1-based files for a 0-based video: rename them). A folder without
   numbers is matched by position, as the clip's frames were selected (it cannot show a gap).
"""

from __future__ import annotations

import logging
import os
import re
from collections.abc import Sequence
from pathlib import Path

import cv2
import numpy as np
from PIL import Image

from gsdit.errors import InputError
from gsdit.io.atomic import atomic_dir
from gsdit.io.clip import Clip
from gsdit.io.preprocess import Geometry, preprocess_geometry

__all__ = [
    "IMAGE_EXTENSIONS",
    "natural_key",
    "list_frames",
    "check_selection",
    "select_indices",
    "read_image",
    "read_frame_folder",
    "read_masks",
    "write_frames",
    "to_uint8",
    "file_number",
    "frame_numbers",
    "match_frame_files",
    "masks_for_clip",
]

log = logging.getLogger(__name__)

IMAGE_EXTENSIONS = (".jpg", ".jpeg", ".png")
MASK_EXTENSIONS = (".png", ".jpg", ".jpeg", ".bmp")


def natural_key(name: str) -> tuple:
    """Sort key that orders the digit runs of ``name`` numerically (``f2`` < ``f10``)."""
    return tuple(int(p) if p.isdigit() else p.lower() for p in re.split(r"(\d+)", name))


def list_frames(
    folder: str | os.PathLike, pattern: str | None = None, extensions: Sequence[str] = IMAGE_EXTENSIONS
) -> list[Path]:
    """Image files of ``folder`` in natural order: those matching ``pattern``, else all ``extensions``."""
    folder = Path(folder)
    if not folder.exists():
        raise InputError(f"frame folder {folder} does not exist")
    if not folder.is_dir():
        raise InputError(f"{folder} is not a folder")
    if pattern is not None:
        files = [p for p in folder.glob(pattern) if p.is_file()]
    else:
        files = [p for p in folder.iterdir() if p.is_file() and p.suffix.lower() in extensions]
    if not files:
        what = f"matching {pattern!r}" if pattern is not None else f"({'/'.join(extensions)})"
        raise InputError(f"folder {folder} has no image files {what}")
    return sorted(files, key=lambda p: natural_key(p.name))


def file_number(path: str | os.PathLike) -> int | None:
    """The frame number of a file: the last run of digits in its name without the extension, else None."""
    name = Path(path).name
    stem = name[: -len(Path(name).suffix)] if Path(name).suffix else name
    runs = re.findall(r"\d+", stem)
    return int(runs[-1]) if runs else None


def frame_numbers(files: Sequence[str | os.PathLike]) -> list[int] | None:
    """The number of each file, or None when the folder is not numbered (a file without, or a repeat)."""
    nums = [file_number(f) for f in files]
    if any(n is None for n in nums) or len(set(nums)) != len(nums):
        return None
    return nums


def match_frame_files(
    files: Sequence[Path],  # the folder's files in natural order (list_frames)
    what: str,  # "depth", "mask": names the folder in messages
    folder: str | os.PathLike,
    *,
    numbers: Sequence[int],  # source frame number of each clip frame
    first_number: int = 0,  # the source's first frame number
    positions: Sequence[int] | None = None,  # source position of each clip frame (for unnumbered folders)
) -> list[Path]:
    """The file of each clip frame, matched by number (module docstring); InputError on a gap."""
    files, numbers = list(files), [int(k) for k in numbers]
    T = len(numbers)
    nums = frame_numbers(files)
    if nums is not None:
        by_number = dict(zip(nums, files, strict=True))
        base = min(nums)
        if base == first_number and all(k in by_number for k in numbers):
            return [by_number[k] for k in numbers]
        if len(files) == T and sorted(nums) == list(range(T)):
            return [by_number[k] for k in range(T)]  # the clip's own folder, one file per clip frame
        missing = [k for k in numbers if k not in by_number]
        counts = f"its files are numbered from {base}, the clip's source frames from {first_number}"
        if not missing:
            raise InputError(f"{what} folder {folder}: {counts}; cannot tell which file is which frame's")
        more = f" ({len(missing)} frames have none)" if len(missing) > 1 else ""
        hint = f"; {counts}" if base != first_number else ""
        raise InputError(f"{what} folder {folder} has no file for frame {missing[0]}{more}{hint}")
    if len(files) == T:
        return files
    if positions is not None and len(positions) == T and len(files) > max(positions):
        return [files[int(i)] for i in positions]
    raise InputError(f"{what} folder {folder} has {len(files)} files, the clip has {T} frames")


def check_selection(start: int = 0, stride: int = 1, max_frames: int | None = None) -> None:
    """Validate a frame selection (raise InputError naming the bad argument)."""
    if int(start) != start or start < 0:
        raise InputError(f"start must be a non-negative integer, got {start!r}")
    if int(stride) != stride or stride < 1:
        raise InputError(f"stride must be a positive integer, got {stride!r}")
    if max_frames is not None and (int(max_frames) != max_frames or max_frames < 1):
        raise InputError(f"max_frames must be a positive integer, got {max_frames!r}")


def select_indices(
    num_frames: int, start: int = 0, stride: int = 1, max_frames: int | None = None
) -> list[int]:
    """Source frame indices ``start, start+stride, ...`` below ``num_frames``, at most ``max_frames``."""
    check_selection(start, stride, max_frames)
    idx = list(range(int(start), int(num_frames), int(stride)))
    if max_frames is not None:
        idx = idx[: int(max_frames)]
    if not idx:
        raise InputError(f"start={start} is past the last frame (the source has {num_frames} frames)")
    return idx


def to_uint8(frames: np.ndarray) -> np.ndarray:
    """uint8 images from uint8, bool (0/255) or float in [0, 1] (clipped, rounded)."""
    a = np.asarray(frames)
    if a.dtype == np.uint8:
        return a
    if a.dtype == np.bool_:
        return a.astype(np.uint8) * 255
    if np.issubdtype(a.dtype, np.floating):
        if not np.all(np.isfinite(a)):
            raise InputError("frames contain non-finite values")
        return np.round(np.clip(a, 0.0, 1.0) * 255.0).astype(np.uint8)
    raise InputError(f"frames must be uint8, bool or float in [0,1], got {a.dtype}")


def read_image(path: str | os.PathLike, flags: int = cv2.IMREAD_COLOR) -> np.ndarray:
    """Read one image: RGB uint8 [H, W, 3] for ``IMREAD_COLOR``; as stored for ``IMREAD_UNCHANGED``."""
    path = Path(path)
    img = cv2.imread(str(path), flags)
    if img is None:
        raise InputError(f"cannot read image {path}")
    if img.ndim == 3 and flags == cv2.IMREAD_COLOR:
        img = cv2.cvtColor(img, cv2.COLOR_BGR2RGB)
    return img


def _read_selected(
    files: list[Path], indices: Sequence[int], flags: int, what: str
) -> tuple[np.ndarray, tuple[int, int]]:
    """Read ``files[i]`` for i in ``indices`` into one array; every image must share the first one's size."""
    first = None
    out = None
    for k, i in enumerate(indices):
        img = read_image(files[i], flags)
        if first is None:
            first = files[i]
            out = np.empty((len(indices), *img.shape), dtype=img.dtype)
        elif img.shape[:2] != out.shape[1:3]:
            raise InputError(
                f"{what} {files[i].name} is {img.shape[1]}x{img.shape[0]}, the first {what} {first.name} "
                f"is {out.shape[2]}x{out.shape[1]}"
            )
        elif img.shape != out.shape[1:] or img.dtype != out.dtype:
            raise InputError(
                f"{what} {files[i].name} has a different format from the first {what} {first.name}"
            )
        out[k] = img
    return out, out.shape[1:3]


def read_frame_folder(
    folder: str | os.PathLike,
    *,
    start: int = 0,
    stride: int = 1,
    max_frames: int | None = None,
    indices: Sequence[int] | None = None,
    pattern: str | None = None,
) -> tuple[np.ndarray, list[int]]:
    """Frames [T, H, W, 3] uint8 RGB of an image folder, and the source indices they were taken from."""
    files = list_frames(folder, pattern)
    if indices is None:
        indices = select_indices(len(files), start, stride, max_frames)
    else:
        indices = _check_indices(indices, len(files), f"frame folder {folder}")
    frames, _ = _read_selected(files, indices, cv2.IMREAD_COLOR, "frame")
    return frames, list(indices)


def _check_indices(indices: Sequence[int], n: int, what: str) -> list[int]:
    indices = [int(i) for i in indices]
    if not indices:
        raise InputError(f"no frames selected from {what}")
    bad = [i for i in indices if i < 0 or i >= n]
    if bad:
        raise InputError(f"frame index {bad[0]} is out of range for {what} ({n} frames)")
    return indices


def read_masks(
    folder: str | os.PathLike,
    *,
    start: int = 0,
    stride: int = 1,
    max_frames: int | None = None,
    indices: Sequence[int] | None = None,
    size: tuple[int, int] | str | None = None,
    resize_mode: str = "crop",
    geometry: Geometry | None = None,
    pattern: str | None = None,
    numbers: Sequence[int] | None = None,
    first_number: int = 0,
) -> np.ndarray:
    """Object masks [T, H, W] bool from a folder of mask images (DAVIS: 0/255 PNG, one per frame).

    Grey/colour masks are True where the grey value is above 127; palette PNGs (DAVIS-2017 style object
    ids) are True where the id is non-zero. Use the same ``indices`` (or start/stride/max_frames) and the
    same ``geometry`` (or size/resize_mode) as the video so that masks and frames stay registered; masks are
    resized by nearest neighbour.

    With the clip's source frame ``numbers`` (and the source's ``first_number``) the files are matched
    by number (module docstring); a missing mask is then an error naming the frame. :func:`masks_for_clip`
    takes all of this from a clip.
    """
    files = list_frames(folder, pattern, extensions=MASK_EXTENSIONS)
    if numbers is not None:
        selected = match_frame_files(
            files, "mask", folder, numbers=numbers, first_number=first_number, positions=indices
        )
    else:
        if indices is None:
            indices = select_indices(len(files), start, stride, max_frames)
        else:
            indices = _check_indices(indices, len(files), f"mask folder {folder}")
        selected = [files[i] for i in indices]
    masks = None
    for k, f in enumerate(selected):
        try:
            with Image.open(f) as im:
                m = np.asarray(im) > 0 if im.mode == "P" else np.asarray(im.convert("L")) > 127
        except OSError as e:
            raise InputError(f"cannot read mask {f}: {e}") from None
        if masks is None:
            masks = np.empty((len(selected), *m.shape), dtype=bool)
        elif m.shape != masks.shape[1:]:
            raise InputError(
                f"mask {f.name} is {m.shape[1]}x{m.shape[0]}, the first mask {selected[0].name} "
                f"is {masks.shape[2]}x{masks.shape[1]}"
            )
        masks[k] = m
    if geometry is None:
        geometry = preprocess_geometry(masks.shape[1:3], size, resize_mode)
    elif tuple(geometry.src_hw) != masks.shape[1:3]:
        raise InputError(
            f"masks in {folder} are {masks.shape[2]}x{masks.shape[1]}, the video is "
            f"{geometry.src_hw[1]}x{geometry.src_hw[0]}"
        )
    return geometry.apply_masks(masks)


def masks_for_clip(folder: str | os.PathLike, clip: Clip, pattern: str | None = None) -> np.ndarray:
    """Object masks [T, H, W] bool of ``clip`` from a mask folder: its frames (by number when
    ``clip.meta`` records them, module docstring) and its preprocessing (``clip.meta["geometry"]``)."""
    meta = clip.meta or {}
    geo = Geometry.from_dict(meta["geometry"]) if "geometry" in meta else None
    masks = read_masks(
        folder,
        indices=meta.get("frame_indices"),
        numbers=meta.get("frame_numbers"),
        first_number=int(meta.get("first_frame_number", 0)),
        geometry=geo,
        pattern=pattern,
    )
    if geo is None and masks.shape[1:] != (clip.height, clip.width):
        raise InputError(
            f"masks in {folder} are {masks.shape[2]}x{masks.shape[1]}, the clip is {clip.width}x{clip.height}"
        )
    return masks


def write_frames(folder: str | os.PathLike, frames: np.ndarray, start_number: int = 0) -> Path:
    """Write frames as ``00000.png, 00001.png, ...`` into ``folder`` (replaced atomically as a whole).

    ``frames``: [T, H, W, 3] uint8 or float in [0, 1], or [T, H, W] grey / bool masks (0/255).
    """
    frames = to_uint8(frames)
    if frames.ndim not in (3, 4) or (frames.ndim == 4 and frames.shape[-1] != 3) or frames.shape[0] == 0:
        raise InputError(f"frames must be [T,H,W,3] or [T,H,W] with T > 0, got {tuple(frames.shape)}")
    folder = Path(folder)
    with atomic_dir(folder) as tmp:
        for t, f in enumerate(frames):
            img = cv2.cvtColor(f, cv2.COLOR_RGB2BGR) if f.ndim == 3 else f
            name = f"{t + start_number:05d}.png"
            if not cv2.imwrite(str(tmp / name), img):
                raise InputError(f"cannot write {folder}: the PNG writer failed on {name}")
    log.debug("wrote %d frames to %s", len(frames), folder)
    return folder
