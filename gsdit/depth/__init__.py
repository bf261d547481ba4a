"""Depth sources: files (16-bit PNG folders, .npy, .npz) and transformers depth-estimation models.

:func:`load_depth` is the one entry point; it returns depth [T, H, W] float32 in metres, registered with the
clip's frames (same frame selection and preprocessing), 0 where there is no measurement.
:func:`complete_depth` fills those holes from the measured neighbours (edge-aware, :mod:`.complete`);
:data:`DEFAULT_DEPTH_MODEL` is the model the pipeline runs when a clip has no depth at all.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from gsdit.depth.complete import complete_depth
from gsdit.depth.files import (
    PNG_DEPTH_SCALE,
    check_scale,
    read_depth_array,
    read_depth_files,
    read_depth_folder,
    register_depth,
    save_depth,
    select_depth_frames,
)
from gsdit.depth.models import (
    DEFAULT_DEPTH_MODEL,
    DepthModel,
    is_model_source,
    load_default_depth_model,
    model_depth_kind,
)
from gsdit.depth.scale import (
    DEFAULT_MAX_DEPTH_RATIO,
    DEFAULT_MEDIAN_DEPTH,
    DEPTH_KINDS,
    align_scale,
    disparity_to_depth,
    to_metric,
)
from gsdit.errors import InputError
from gsdit.io.clip import Clip
from gsdit.io.frames import list_frames, match_frame_files
from gsdit.io.preprocess import Geometry

__all__ = [
    "load_depth",
    "save_depth",
    "complete_depth",
    "DepthModel",
    "DEFAULT_DEPTH_MODEL",
    "load_default_depth_model",
    "model_depth_kind",
    "is_model_source",
    "read_depth_array",
    "read_depth_folder",
    "register_depth",
    "select_depth_frames",
    "align_scale",
    "disparity_to_depth",
    "to_metric",
    "DEPTH_KINDS",
    "DEFAULT_MEDIAN_DEPTH",
    "DEFAULT_MAX_DEPTH_RATIO",
    "PNG_DEPTH_SCALE",
]

log = logging.getLogger(__name__)


def load_depth(
    source: str | os.PathLike | DepthModel,
    clip_or_frames: Clip | np.ndarray,
    *,
    scale: float | None = None,
    indices: Sequence[int] | None = None,
    pattern: str | None = None,
    kind: str = "auto",
    median_depth: float = DEFAULT_MEDIAN_DEPTH,
    max_depth_ratio: float = DEFAULT_MAX_DEPTH_RATIO,
    device: str | None = "cpu",
    dtype=None,
    batch_size: int = 4,
    progress: bool = True,
) -> np.ndarray:  # [T, H, W] float32 metres
    """Depth in metres for every frame of a clip, from files or a depth model.

    ``source``:
      - a folder of 16-bit PNGs (``pattern`` default ``"*.png"``; ``scale`` metres/unit, default 0.001);
      - a ``.npy`` / ``.npz`` file in metres (times ``scale`` if given);
      - a transformers depth model: a folder with config.json, a hub id such as
        ``"depth-anything/Depth-Anything-V2-Small-hf"``, or ``"hf:<id>"`` (or a loaded
        :class:`DepthModel`). It runs on the clip's
        (preprocessed) frames; relative models go through the scale policy of :mod:`gsdit.depth.scale`
        (``median_depth``, ``max_depth_ratio``), ``kind`` overrides the model's kind.

    ``clip_or_frames``: a :class:`~gsdit.io.clip.Clip` (its ``meta`` from :func:`gsdit.io.load_clip` carries
    the source frame indices and preprocessing geometry used to register file depth) or frames [T, H, W, 3].
    ``indices`` overrides the source frame index of each clip frame (see :mod:`gsdit.depth.files`); without
    it, a PNG folder is matched to a loaded clip's frames by the numbers in the file names (``clip.meta
    ["frame_numbers"]``, :mod:`gsdit.io.frames`), so that a missing file is an error naming the frame.
    """
    # 1. What the depth must look like
    numbers, first_number = None, 0
    if isinstance(clip_or_frames, Clip):
        frames = clip_or_frames.frames
        meta = clip_or_frames.meta or {}
        if indices is None:
            indices = meta.get("frame_indices")
            numbers = meta.get("frame_numbers")  # depth folders are matched by number (gsdit.io.frames)
            first_number = int(meta.get("first_frame_number", 0))
        geometry = Geometry.from_dict(meta["geometry"]) if "geometry" in meta else None
    else:
        frames = np.asarray(clip_or_frames)
        geometry = None
        if frames.ndim != 4 or frames.shape[-1] != 3:
            raise InputError(f"frames must be [T,H,W,3], got shape {frames.shape}")
    T, H, W = frames.shape[:3]
    if numbers is not None and len(numbers) != T:
        numbers = None  # meta from elsewhere: fall back to positions

    # 2. A depth model runs on the frames themselves
    if isinstance(source, DepthModel) or is_model_source(source):
        if scale is not None:
            raise InputError("scale applies to depth files, not to depth models")
        if isinstance(source, DepthModel):
            model = source
        else:
            model = DepthModel.from_pretrained(str(source), device=device, dtype=dtype, kind=kind)
        return model.predict_depth(
            np.ascontiguousarray(frames, dtype=np.uint8),
            batch_size=batch_size,
            progress=progress,
            median_depth=median_depth,
            max_depth_ratio=max_depth_ratio,
        )

    # 3. Files: select the frames, read, register in space
    path = Path(source)
    if not path.exists():
        raise InputError(f"depth source {path} does not exist")
    if path.is_dir():
        files = list_frames(path, pattern or "*.png", extensions=(".png",))
        if numbers is not None:
            selected = match_frame_files(
                files, "depth", path, numbers=numbers, first_number=first_number, positions=indices
            )
        else:
            selected = [files[i] for i in select_depth_frames((len(files),), (T, H, W), indices, path.name)]
        depth = read_depth_files(selected, scale=scale)
        return register_depth(
            depth, num_frames=T, size=(H, W), geometry=geometry, name=path.name, frames_selected=True
        )
    arr = read_depth_array(path)  # memory-mapped for .npy: only the selected frames are read
    depth = register_depth(arr, num_frames=T, size=(H, W), indices=indices, geometry=geometry, name=path.name)
    if scale is not None:
        depth = depth * np.float32(check_scale(scale))
    return depth
