"""Loading what a command works on: the clip (video, frame folder or RGB-D folder), its depth, poses and
an edit mask. Every function returns a new, checked :class:`~gsdit.io.clip.Clip` (clips are frozen).

Depth, in order: ``--depth`` (files or a model); else the clip's own (an RGB-D folder's sensor depth); else,
where the command needs depth, :data:`~gsdit.depth.DEFAULT_DEPTH_MODEL`, loaded by
:func:`default_depth_model` before any heavy work (offline it fails there, in one line). Then, unless
``--no-complete-depth``, the pixels without a value are filled by :func:`gsdit.depth.complete_depth` and
marked in ``clip.depth_completed``.
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np

from gsdit.core.depth import valid_depth
from gsdit.depth import DepthModel, complete_depth, load_default_depth_model, load_depth
from gsdit.errors import InputError
from gsdit.io.clip import Clip
from gsdit.io.frames import masks_for_clip
from gsdit.io.rgbd import is_rgbd_folder, load_poses, load_rgbd_folder
from gsdit.io.video import load_clip
from gsdit.pipeline.options import ClipOptions, DepthOptions
from gsdit.pipeline.sizes import parse_size

__all__ = [
    "load_source",
    "brings_own_depth",
    "default_depth_model",
    "with_depth",
    "with_poses",
    "load_edit_mask",
    "input_paths",
]

log = logging.getLogger(__name__)


def _video(opts: ClipOptions) -> Path:
    video = Path(opts.video)
    if not video.exists():
        raise InputError(f"input video not found: {video}")
    return video


def brings_own_depth(opts: ClipOptions) -> bool:
    """True when :func:`load_source` reads ``opts.video`` as an RGB-D folder, with its sensor depth."""
    return is_rgbd_folder(_video(opts)) and opts.pattern is None


def default_depth_model(
    clip_opts: ClipOptions, depth_opts: DepthOptions, needs_depth: bool = True, device: str | None = None
) -> DepthModel | None:
    """The default depth model (:func:`gsdit.depth.load_default_depth_model`) when the command needs depth
    and neither ``--depth`` nor the clip gives it; else None. Call it before any heavy work."""
    if depth_opts.depth is not None or not needs_depth or brings_own_depth(clip_opts):
        return None
    return load_default_depth_model(device=device or "cpu")


def load_source(opts: ClipOptions) -> Clip:
    """A clip from a video, a frame folder or a posed RGB-D folder (with its sensor depth and poses)."""
    video = _video(opts)
    if brings_own_depth(opts):
        if opts.size is not None:
            raise InputError(
                "--size is not supported for RGB-D folders (their depth and K are used as recorded)"
            )
        return load_rgbd_folder(video, max_frames=opts.frames, stride=opts.stride, start=opts.start)
    return load_clip(
        video,
        max_frames=opts.frames,
        stride=opts.stride,
        start=opts.start,
        size=parse_size(opts.size, "--size"),
        resize_mode=opts.resize_mode,
        fps=opts.fps,
        K=opts.intrinsics,
        fov=opts.fov,
        pattern=opts.pattern,
    )


def with_depth(
    clip: Clip,
    opts: DepthOptions,
    progress: bool = True,
    device: str | None = None,
    model: DepthModel | None = None,
) -> Clip:
    """The clip with its depth (module docstring): ``opts.depth`` (files or a depth model), else the clip's
    own, else ``model`` (from :func:`default_depth_model`); completed unless ``opts.complete_depth`` is off.
    Unchanged without any."""
    extra = {} if device is None else {"device": device}
    if opts.depth is not None:
        depth = load_depth(
            opts.depth,
            clip,
            scale=opts.depth_scale,
            pattern=opts.depth_pattern,
            median_depth=opts.median_depth,
            progress=progress,
            **extra,
        )
        what = f"--depth {opts.depth}"
    elif clip.depth is None and model is not None:
        depth = load_depth(model, clip, median_depth=opts.median_depth, progress=progress)
        what = f"the depth of {model.name}"
    else:
        depth, what = clip.depth, None
    if depth is None:
        return clip
    if what is not None:
        if np.shape(depth) != (clip.num_frames, clip.height, clip.width):
            raise InputError(
                f"{what} is {np.shape(depth)}, the clip is {(clip.num_frames, clip.height, clip.width)}"
            )
        if not valid_depth(depth).any():
            raise InputError(f"{what} has no valid value (all zero or non-finite)")
    completed = None
    if opts.complete_depth:
        depth, completed = complete_depth(depth)
        if completed.any():
            pct = 100 * completed.mean()
            log.info("depth: %.1f %% of the pixels had no value; completed from their neighbours", pct)
    return clip.with_(depth=depth, depth_completed=completed)


def with_poses(clip: Clip, poses: Path | None) -> Clip:
    """The clip with camera-to-world poses from ``poses`` (the clip's selected frames of them)."""
    if poses is None:
        return clip
    c2w = load_poses(poses)
    idx = (clip.meta or {}).get("frame_indices")
    if idx is not None and len(c2w) > max(idx):
        c2w = c2w[idx]
    if len(c2w) != clip.num_frames:
        raise InputError(f"--poses has {len(c2w)} poses, the clip has {clip.num_frames} frames")
    return clip.with_(c2w=c2w)


def load_edit_mask(path: Path, clip: Clip) -> np.ndarray:  # [T, H, W] or [H, W] bool
    """The object mask of an edit, from a folder of mask images or a .npy/.npz array."""
    path = Path(path)
    if not path.exists():
        raise InputError(f"--edit-mask not found: {path}")
    if path.is_dir():
        return masks_for_clip(path, clip)
    try:
        loaded = np.load(path, allow_pickle=False)
        if isinstance(loaded, np.lib.npyio.NpzFile):
            with loaded:
                if not loaded.files:
                    raise InputError(f"--edit-mask {path} holds no array")
                m = loaded[loaded.files[0]]
        else:
            m = loaded
    except (OSError, ValueError) as e:
        raise InputError(f"cannot read --edit-mask {path}: {e}") from None
    m = np.asarray(m).astype(bool)
    if m.shape not in ((clip.height, clip.width), (clip.num_frames, clip.height, clip.width)):
        raise InputError(
            f"--edit-mask {path.name} has shape {m.shape}, the clip is "
            f"{clip.num_frames}x{clip.height}x{clip.width}"
        )
    return m


def input_paths(*values) -> list[Path]:
    """The paths among ``values`` that exist on disk (inputs an output folder must never contain)."""
    out = []
    for v in values:
        if v is None:
            continue
        p = Path(v)
        if p.exists():
            out.append(p)
    return out
