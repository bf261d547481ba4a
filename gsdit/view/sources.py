"""What ``gsdit view`` shows: a field, its cameras and the output folder the page writes into.

SOURCE is one of

- an **output folder** of ``gsdit render`` (it holds ``summary.json``): its cameras are the folders its
  manifest lists with a ``trajectory.json``; its field is ``field.npz`` (``render --save-field``), else it
  is rebuilt from the folder's ``input.mp4`` with the depth and field options given (``--depth`` ...: the
  colours then come from the coded video, so "look through" is close to, not exactly, the render);
  the page writes into this folder;
- a **field.npz** (``gsdit render --save-field``): the page writes into ``--out``, by default the folder
  holding the file when that is a gsdit output folder (whose cameras are shown, with those of ``--out``);
- a **clip** (video, frame folder or RGB-D folder) with ``--depth``, as ``gsdit render`` takes it (the same
  option groups, and the same one-line errors); the page writes into ``--out``.

``--poses`` gives a field.npz or an output folder the clip's camera-to-world poses (global cameras need
them; without them such cameras are left out, and a warning says so).
"""

from __future__ import annotations

import json
import logging
import zipfile
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from gsdit.camera import Trajectory, load_trajectory
from gsdit.errors import InputError
from gsdit.field import PseudoGaussianField, load_field
from gsdit.io.rgbd import load_poses
from gsdit.pipeline.field import build_field, check_field_options
from gsdit.pipeline.options import ClipOptions, DepthOptions, FieldFrom, FieldOptions
from gsdit.pipeline.outputs import MANIFEST, check_output_dir, manifest_files
from gsdit.pipeline.references import check_reference_clip
from gsdit.pipeline.sizes import check_frames
from gsdit.pipeline.source import default_depth_model, input_paths, load_source, with_depth, with_poses

__all__ = ["ViewSource", "load_view_source", "is_output_folder", "output_cameras"]

log = logging.getLogger(__name__)

DEFAULT_FPS = 24.0


@dataclass
class ViewSource:
    """A field to view, the cameras to show beside it, and where the page may write."""

    field: PseudoGaussianField
    out_dir: Path  # the output folder: every file the page writes lies below it
    fps: float = DEFAULT_FPS
    src_c2w: np.ndarray | None = None  # [T, 4, 4] the clip's poses (posed clips), else None
    cameras: dict[str, Trajectory] = field(default_factory=dict)  # folder name -> trajectory
    name: str = "clip"
    kind: str = "clip"  # "output", "field" or "clip"
    warnings: list[str] = field(default_factory=list)

    @property
    def num_frames(self) -> int:
        return self.field.num_frames

    @property
    def height(self) -> int:
        return self.field.image_size[0]

    @property
    def width(self) -> int:
        return self.field.image_size[1]

    @property
    def K(self) -> np.ndarray:  # [3, 3]
        return self.field.K


def is_output_folder(path: Path) -> bool:
    """True for a folder holding a gsdit manifest (an output folder of render/generate/demo)."""
    return Path(path).is_dir() and manifest_files(Path(path)) is not None


def _summary(out_dir: Path) -> dict:
    try:
        doc = json.loads((out_dir / MANIFEST).read_text())
    except (OSError, ValueError):
        return {}
    return doc if isinstance(doc, dict) else {}


def output_cameras(out_dir: Path, num_frames: int) -> dict[str, Trajectory]:
    """Every camera of an output folder: folder name -> its trajectory.json, in the manifest's order."""
    files = manifest_files(out_dir) or set()
    cams = [c.get("folder") for c in _summary(out_dir).get("cameras", []) if isinstance(c, dict)]
    cams += sorted(f[: -len("/trajectory.json")] for f in files if f.endswith("/trajectory.json"))
    out: dict[str, Trajectory] = {}
    for folder in cams:
        if not isinstance(folder, str) or folder in out or "/" in folder:
            continue
        path = out_dir / folder / "trajectory.json"
        if path.is_file():
            out[folder] = load_trajectory(path, num_frames=num_frames)
    return out


def _load_field(path: Path) -> PseudoGaussianField:
    try:
        return load_field(path)
    except zipfile.BadZipFile:  # gsdit.io.npz lets it through
        raise InputError(f"{path}: cannot read field.npz (not an .npz archive)") from None


def _poses(path: Path | None, num_frames: int) -> np.ndarray | None:
    if path is None:
        return None
    c2w = load_poses(path)
    if len(c2w) != num_frames:
        raise InputError(f"--poses has {len(c2w)} poses, the field has {num_frames} frames")
    return c2w


def _drop_unplaceable(src: ViewSource) -> None:
    """Global cameras need the clip's poses: leave them out (with a warning) when there are none."""
    if src.src_c2w is not None:
        return
    for name in [n for n, t in src.cameras.items() if t.mode == "global"]:
        del src.cameras[name]
        src.warnings.append(f"camera {name} is a global trajectory: pass --poses to show it")


def _clip_field(clip_opts: ClipOptions, depth: DepthOptions, fld: FieldOptions):
    model = default_depth_model(clip_opts, depth, fld.field_from is FieldFrom.depth)
    clip = with_poses(load_source(clip_opts), fld.poses)
    check_reference_clip(clip, fld)
    clip = with_depth(clip, depth, progress=False, model=model)
    return clip, build_field(clip, fld)


def _gsdit_folder_out(path: Path, out: Path | None, what: str) -> Path:
    if out is not None:
        return Path(out)
    if is_output_folder(path.parent):
        return path.parent
    raise InputError(f"{what} {path}: pass --out DIR, the folder where the viewer saves paths and renders")


def load_view_source(
    clip_opts: ClipOptions,
    depth_opts: DepthOptions | None = None,
    field_opts: FieldOptions | None = None,
    out: Path | None = None,
) -> ViewSource:
    """The :class:`ViewSource` of ``clip_opts.video`` (module docstring); every problem is one
    :class:`~gsdit.errors.InputError` line, as ``gsdit render`` words it."""
    depth_opts = depth_opts or DepthOptions()
    field_opts = field_opts or FieldOptions()
    check_frames(clip_opts.frames)
    check_field_options(field_opts)
    path = Path(clip_opts.video)
    if is_output_folder(path):
        summary = _summary(path)
        fps = float((summary.get("clip") or {}).get("fps") or DEFAULT_FPS)
        if (path / "field.npz").is_file():
            fld = _load_field(path / "field.npz")
            c2w = _poses(field_opts.poses, fld.num_frames)
        elif depth_opts.depth is None:
            raise InputError(
                f"{path} holds no field.npz (render with --save-field): pass --depth to rebuild the field "
                "from its input.mp4"
            )
        else:
            clip, fld = _clip_field(replace(clip_opts, video=path / "input.mp4"), depth_opts, field_opts)
            c2w, fps = clip.c2w, clip.fps
        if out is not None and Path(out).resolve() != path.resolve():
            raise InputError(f"--out: the viewer of the output folder {path} writes into it; drop --out")
        src = ViewSource(fld, path, fps, c2w, output_cameras(path, fld.num_frames), path.name, "output")
    elif path.is_file() and path.suffix == ".npz" and depth_opts.depth is None:
        fld = _load_field(path)
        out_dir = _gsdit_folder_out(path, out, "field")
        fps = float((_summary(path.parent).get("clip") or {}).get("fps") or DEFAULT_FPS)
        c2w = _poses(field_opts.poses, fld.num_frames)
        cams = {}  # the cameras of the field's own output folder, then those of --out
        for folder in dict.fromkeys([path.parent, out_dir]):
            if is_output_folder(folder):
                cams.update(output_cameras(folder, fld.num_frames))
        src = ViewSource(fld, out_dir, fps, c2w, cams, path.stem, "field")
    else:
        if out is None:
            load_source(clip_opts)  # a missing or unreadable clip first, in render's words
            raise InputError("pass --out DIR: the folder where the viewer saves paths and renders")
        inputs = input_paths(clip_opts.video, clip_opts.intrinsics, depth_opts.depth, field_opts.poses)
        if not is_output_folder(Path(out)):
            check_output_dir(Path(out), False, inputs)
        clip, fld = _clip_field(clip_opts, depth_opts, field_opts)
        cams = output_cameras(Path(out), fld.num_frames) if is_output_folder(Path(out)) else {}
        src = ViewSource(fld, Path(out), clip.fps, clip.c2w, cams, clip.name, "clip")
    _drop_unplaceable(src)
    for w in src.warnings:
        log.warning(w)
    return src
