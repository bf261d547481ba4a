"""Multi-camera shooting: one pseudo 4D Gaussian field rendered along many cameras, written to disk.

Output folder layout (every file written atomically; the folder appears whole at the end):

    OUT/input.mp4                  the (preprocessed) source clip
    OUT/<camera>/guidance.mp4      the field rendered along the camera (GS-DiT's guidance video)
    OUT/<camera>/mask.mp4          its coverage (white where the field covers the pixel)
    OUT/<camera>/trajectory.json   the trajectory used (DESIGN.md schema)
    OUT/<camera>/<file of FORMAT>  the same camera for other tools (``export_cameras``: transforms.json, ...)
    OUT/contact_sheet.png          the input and every camera at the first, middle and last frame
    OUT/cameras.png                the camera paths and frustums
    OUT/summary.json               what was run: cameras, sizes, coverage, timings, depth completion
"""

from __future__ import annotations

import json
import logging
import re
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from gsdit.camera import Trajectory, preview_trajectory, save_trajectory, validate_trajectory
from gsdit.camera.formats import ExportContext, formats, get_format, write_cameras
from gsdit.core.depth import valid_depth
from gsdit.errors import InputError
from gsdit.field import PseudoGaussianField, RenderedVideo, render_field
from gsdit.io.clip import Clip
from gsdit.io.contact_sheet import save_contact_sheet
from gsdit.io.video import write_video
from gsdit.pipeline.outputs import MANIFEST, check_output_dir, list_files, output_dir

__all__ = [
    "CameraResult",
    "ReshootResult",
    "reshoot",
    "camera_folder_name",
    "check_trajectories",
    "check_export_formats",
    "export_filename",
    "CAMERA_FILES",
    "write_camera_files",
    "depth_summary",
]

log = logging.getLogger(__name__)


@dataclass
class CameraResult:
    name: str
    folder: Path
    coverage: float  # mean alpha over all frames
    seconds: float


@dataclass
class ReshootResult:
    out_dir: Path
    cameras: list[CameraResult] = field(default_factory=list)
    seconds: float = 0.0


def camera_folder_name(name: str, taken: set[str]) -> str:
    base = re.sub(r"[^A-Za-z0-9._-]+", "_", name).strip("._") or "camera"
    folder, k = base, 2
    while folder in taken:
        folder, k = f"{base}-{k}", k + 1
    taken.add(folder)
    return folder


EXPORT_FILENAMES = {
    "nerfstudio": "transforms.json",
    "camera-path": "camera_path.json",
    "realestate10k": "realestate10k.txt",
}
"""File names of the cameras written for other tools (else ``cameras-FORMAT`` with the format's suffix)."""


def export_filename(fmt: str) -> str:
    f = get_format(fmt)
    return EXPORT_FILENAMES.get(fmt, f"cameras-{fmt}{f.suffixes[0] if f.suffixes else '.txt'}")


def check_export_formats(names: Sequence[str]) -> None:
    """Every ``--export-cameras`` FORMAT is one gsdit writes (before any work)."""
    for name in names:
        if name == "gsdit":
            raise InputError("--export-cameras gsdit: every camera folder holds trajectory.json already")
        if get_format(name).write is None:
            writable = ", ".join(n for n, f in formats().items() if f.write is not None and n != "gsdit")
            raise InputError(
                f"--export-cameras {name}: gsdit reads it but does not write it; it writes {writable}"
            )


CAMERA_FILES = ("guidance.mp4", "mask.mp4", "trajectory.json")
"""What every camera folder holds (``export_cameras`` may add more)."""


def write_camera_files(
    folder: Path, video: RenderedVideo, traj: Trajectory, fps: float, crf: int = 18
) -> None:
    """One camera's :data:`CAMERA_FILES` in ``folder``: guidance video, coverage mask, trajectory."""
    write_video(folder / "guidance.mp4", video.rgb_uint8(), fps, crf=crf)
    write_video(folder / "mask.mp4", video.mask_uint8(), fps, crf=crf)
    save_trajectory(traj, folder / "trajectory.json")


def depth_summary(clip: Clip) -> dict | None:
    """The ``depth`` entry of summary.json: the fraction of pixels completed (filled in from neighbours,
    :func:`gsdit.depth.complete_depth`) and the fraction still without depth; None without depth."""
    if clip.depth is None:
        return None
    completed = 0.0 if clip.depth_completed is None else float(clip.depth_completed.mean())
    return {"completed_fraction": completed, "missing_fraction": float((~valid_depth(clip.depth)).mean())}


def check_trajectories(clip: Clip, trajectories: Sequence[Trajectory]) -> None:
    """Every camera fits the clip (frame count, K, a posed clip for global cameras)."""
    for traj in trajectories:
        validate_trajectory(traj, clip.num_frames)
        if traj.mode == "global" and clip.c2w is None:
            raise InputError(f"camera '{traj.name}' is a global trajectory: the clip needs poses (--poses)")


def reshoot(
    clip: Clip,
    field: PseudoGaussianField,
    trajectories: Sequence[Trajectory],
    out_dir: str | Path,
    backend: str = "auto",
    progress=None,  # a rich.progress.Progress, or None
    overwrite: bool = False,
    crf: int = 18,
    extra_rows: Sequence[tuple[str, np.ndarray]] = (),
    extra_outputs: Callable[[Path], None] | None = None,
    inputs: Sequence[Path] = (),
    export_cameras: Sequence[str] = (),
    sizing: str = "adaptive",
) -> ReshootResult:
    """Render ``field`` along every trajectory and write the output folder described above.

    ``extra_outputs(tmp)`` may write more files into the folder before it is put in place (they are listed
    in the manifest too); ``inputs`` are paths the output folder must not contain (see
    :mod:`gsdit.pipeline.outputs` for what happens to an existing folder).
    """
    out_dir = Path(out_dir)
    check_output_dir(out_dir, overwrite, inputs)
    t_start = time.perf_counter()
    # 1. Validate every camera before any work, so bad input fails before minutes of rendering.
    check_trajectories(clip, trajectories)
    check_export_formats(export_cameras)
    export_ctx = ExportContext(width=clip.width, height=clip.height, K=clip.K, fps=clip.fps)
    result = ReshootResult(out_dir=out_dir)
    rows: list[tuple[str, np.ndarray]] = [("input", clip.frames), *extra_rows]
    summary_cams = []
    with output_dir(out_dir, overwrite) as tmp:
        # 2. The source clip, for side-by-side viewing.
        write_video(tmp / "input.mp4", clip.frames, clip.fps, crf=crf)
        taken: set[str] = set()
        # 3. One render per camera: guidance video, coverage mask, trajectory.
        for traj in trajectories:
            t0 = time.perf_counter()
            folder = camera_folder_name(traj.name, taken)
            task = None
            if progress is not None:
                task = progress.add_task(f"render {traj.name}", total=len(traj))
            video = render_field(
                field,
                traj,
                src_c2w=clip.c2w,
                backend=backend,
                on_frame=(lambda i, task=task: progress.advance(task)) if task is not None else None,
                sizing=sizing,
            )
            cam_dir = tmp / folder
            cam_dir.mkdir()
            write_camera_files(cam_dir, video, traj, clip.fps, crf=crf)
            for fmt in export_cameras:
                write_cameras(traj, cam_dir / export_filename(fmt), fmt, export_ctx)
            cov = float(video.alpha.mean())
            secs = time.perf_counter() - t0
            result.cameras.append(CameraResult(traj.name, out_dir / folder, cov, secs))
            summary_cams.append(
                {"name": traj.name, "folder": folder, "mode": traj.mode, "coverage": cov, "seconds": secs}
            )
            rows.append((traj.name, video.rgb_uint8()))
            log.info("camera %s: coverage %.3f, %.1f s", traj.name, cov, secs)
        # 4. What a person looks at first: the contact sheet and the camera paths.
        save_contact_sheet(tmp / "contact_sheet.png", rows)
        any_global = any(t.mode == "global" for t in trajectories)
        preview_trajectory(
            list(trajectories),
            tmp / "cameras.png",
            K=clip.K,
            width=clip.width,
            height=clip.height,
            src_c2w=clip.c2w if any_global else None,  # relative cameras: drawn in source coordinates
            title=f"{len(trajectories)} camera{'s' if len(trajectories) > 1 else ''} of {clip.name}",
        )
        if extra_outputs is not None:
            extra_outputs(tmp)
        result.seconds = time.perf_counter() - t_start
        manifest = {
            "tool": "gsdit",
            "clip": {
                "name": clip.name,
                "frames": clip.num_frames,
                "height": clip.height,
                "width": clip.width,
                "fps": clip.fps,
                "K": clip.K.tolist(),
            },
            "depth": depth_summary(clip),
            "field": {"source": field.source, "gaussians": field.num_gaussians},
            "backend": backend,
            "cameras": summary_cams,
            "seconds": result.seconds,
            "files": sorted([*list_files(tmp), MANIFEST]),
        }
        (tmp / MANIFEST).write_text(json.dumps(manifest, indent=2))
    return result
