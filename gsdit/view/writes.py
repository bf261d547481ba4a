"""What the page writes, and only below its output folder: saved paths and rendered paths.

- "Save path": ``OUT/<name>.trajectory.json`` (gsdit), ``OUT/<name>.transforms.json`` (nerfstudio),
  ``OUT/<name>.camera_path.json`` (camera-path), ``OUT/<name>.realestate10k.txt`` (realestate10k), by
  :func:`gsdit.camera.formats.write_cameras` (atomic);
- "Render path": ``OUT/<name>/`` with ``guidance.mp4``, ``mask.mp4`` and ``trajectory.json`` as ``gsdit
  render`` writes a camera folder (:func:`gsdit.field.render_field` + :func:`gsdit.io.video.write_video`),
  the folder written whole in a hidden temporary and moved into place (:func:`gsdit.io.atomic.atomic_dir`).

``<name>`` must be one plain name (:func:`gsdit.utils.names.safe_name`: no ``/``, ``\\``, ``..``). Every file
written is added to the folder's manifest (``summary.json``,
:func:`gsdit.pipeline.outputs.record_outputs`), so a later ``gsdit render`` into the folder knows them as
gsdit's; a folder without a manifest gets one first. A name whose file (or folder) exists but is not
gsdit's is refused: the page never replaces a user's file.
"""

from __future__ import annotations

import json
import threading
from collections.abc import Callable
from pathlib import Path

from gsdit.camera import Trajectory
from gsdit.camera.formats import ExportContext, write_cameras
from gsdit.errors import InputError
from gsdit.field import render_field
from gsdit.io.atomic import atomic_dir, atomic_path
from gsdit.pipeline.outputs import MANIFEST, list_files, manifest_files, record_outputs
from gsdit.pipeline.reshoot import CAMERA_FILES, export_filename, write_camera_files
from gsdit.utils.names import safe_name
from gsdit.view.sources import ViewSource

__all__ = ["SAVE_FORMATS", "saved_filename", "OutputFolder"]

SAVE_FORMATS = ("gsdit", "nerfstudio", "camera-path", "realestate10k")


def saved_filename(name: str, fmt: str) -> str:
    """``designed.trajectory.json``, ``designed.transforms.json``, ..."""
    if fmt not in SAVE_FORMATS:
        raise InputError(f"Save format must be one of {', '.join(SAVE_FORMATS)}, got {fmt!r}")
    return f"{name}.{'trajectory.json' if fmt == 'gsdit' else export_filename(fmt)}"


class OutputFolder:
    """The viewer's output folder: safe targets, atomic writes, the manifest kept (module docstring)."""

    def __init__(self, source: ViewSource) -> None:
        self.source = source
        self.root = Path(source.out_dir)
        self._lock = threading.Lock()  # the manifest is written from the page and from render jobs

    def _ensure_manifest(self) -> None:
        if manifest_files(self.root) is not None:
            return
        src = self.source
        doc = {
            "tool": "gsdit",
            "command": "view",
            "clip": {
                "name": src.name,
                "frames": src.num_frames,
                "height": src.height,
                "width": src.width,
                "fps": src.fps,
                "K": src.K.tolist(),
            },
            "cameras": [],
            "files": [MANIFEST],
        }
        self.root.mkdir(parents=True, exist_ok=True)
        with atomic_path(self.root / MANIFEST) as tmp:
            tmp.write_text(json.dumps(doc, indent=2))

    def target(self, name: str, rel: str | None = None) -> Path:
        """``OUT/rel`` (default ``OUT/name``) for a plain ``name``; refused if it holds a file not gsdit's."""
        safe_name(name, "Path name")
        rel = rel or name
        path = self.root / rel
        if not path.resolve().is_relative_to(self.root.resolve()):
            raise InputError(f"Path name {name!r} leads out of the output folder {self.root}")
        known = manifest_files(self.root) or set()
        if path.is_dir():
            theirs = [f"{rel}/{f}" for f in list_files(path) if f"{rel}/{f}" not in known]
            if theirs:
                raise InputError(
                    f"{path} holds files gsdit did not write (e.g. {theirs[0]}): choose another Path name"
                )
        elif path.exists() and rel not in known:
            raise InputError(f"{path} is not a file gsdit wrote: choose another Path name")
        return path

    def save_path(self, traj: Trajectory, name: str, fmt: str) -> Path:
        """Write ``traj`` as ``OUT/<name>.<ext>`` in ``fmt``; returns the path."""
        rel = saved_filename(safe_name(name, "Path name"), fmt)
        src = self.source
        with self._lock:
            path = self.target(name, rel)
            if path.is_dir():
                raise InputError(f"{path} is a folder: choose another Path name")
            self._ensure_manifest()
            write_cameras(traj, path, fmt, ExportContext(src.width, src.height, src.K, src.fps))
            record_outputs(self.root, [rel])
        return path

    def render_path(
        self, traj: Trajectory, name: str, on_frame: Callable[[int, int], None] | None = None
    ) -> Path:
        """Render ``traj`` into ``OUT/<name>/`` (module docstring); ``on_frame(done, total)`` after each
        frame. Returns the folder."""
        with self._lock:
            folder = self.target(name)
            if folder.exists() and not folder.is_dir():
                raise InputError(f"{folder} is a file: choose another Path name")
        src = self.source
        n = len(traj)
        video = render_field(
            src.field,
            traj,
            src_c2w=src.src_c2w,
            on_frame=None if on_frame is None else (lambda i: on_frame(i + 1, n)),
        )
        with self._lock:
            self.target(name)  # the folder may have changed while rendering
            self._ensure_manifest()
            with atomic_dir(folder) as tmp:
                write_camera_files(tmp, video, traj, src.fps)
            record_outputs(self.root, [f"{name}/{f}" for f in CAMERA_FILES])
        return folder
