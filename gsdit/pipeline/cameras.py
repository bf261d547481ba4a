"""``gsdit trajectory convert`` and ``validate``: camera paths between gsdit and other tools' formats."""

from __future__ import annotations

from pathlib import Path

from gsdit.camera import Trajectory, validate_trajectory
from gsdit.camera.formats import ExportContext, formats, get_format, write_cameras
from gsdit.errors import InputError
from gsdit.io.outputs import check_output_file
from gsdit.pipeline.options import CameraOptions
from gsdit.pipeline.trajectories import Shot, read_trajectory_file

__all__ = ["output_format", "convert_cameras"]

# Output names that say their format (else the suffix does: .json -> gsdit, .txt -> realestate10k).
_NAMED = {"transforms.json": "nerfstudio", "camera_path.json": "camera-path"}
_BY_SUFFIX = {".json": "gsdit", ".txt": "realestate10k"}


def output_format(out: Path, to: str | None) -> str:
    """The format to write ``out`` in: ``to``, else by its name (transforms.json, camera_path.json) or
    suffix (.json: gsdit, .txt: realestate10k)."""
    if to is not None:
        f = get_format(to)
        if f.write is None:
            writable = ", ".join(n for n, g in formats().items() if g.write is not None)
            raise InputError(f"--to {to}: gsdit reads it but does not write it ({writable})")
        return to
    name = _NAMED.get(out.name) or _BY_SUFFIX.get(out.suffix.lower())
    if name is None:
        raise InputError(f"{out}: cannot tell the format from its name; pass --to")
    return name


def _export_context(traj: Trajectory, fmt: str, shot: Shot | None, fps: float) -> ExportContext:
    if shot is not None:
        return ExportContext(width=shot.width, height=shot.height, K=shot.K, fps=fps)
    if traj.K is None:
        if fmt == "gsdit":  # gsdit JSON keeps "the clip's K" as it is
            return ExportContext(width=0, height=0, fps=fps)
        raise InputError(f"camera '{traj.name}' keeps the clip's intrinsics: pass --size (and --fov)")
    cx, cy = traj.K[0, 0, 2], traj.K[0, 1, 2]  # a centred principal point gives the size
    return ExportContext(width=int(round(2 * cx)), height=int(round(2 * cy)), K=traj.K[0], fps=fps)


def convert_cameras(
    inp: Path,
    out: Path,
    opts: CameraOptions,
    to: str | None = None,
    shot: Shot | None = None,
    keep_world: bool = False,
    fps: float = 24.0,
) -> list[Path]:
    """Read ``inp`` as ``gsdit render`` would (anchored to its first camera unless ``keep_world``; fitted to
    ``shot`` when given) and write it to ``out`` in format ``to``; a file of several cameras gives one
    output per camera, named ``OUT-<camera>``."""
    fmt = output_format(out, to)
    check_output_file(out, "OUT")
    trajs = read_trajectory_file(Path(inp), shot, opts, keep_world=keep_world)
    paths = []
    for traj in trajs:
        validate_trajectory(traj, where=f"{inp} camera '{traj.name}'")
        dest = out if len(trajs) == 1 else out.with_name(f"{out.stem}-{traj.name}{out.suffix}")
        paths.append(write_cameras(traj, dest, fmt, _export_context(traj, fmt, shot, fps)))
    return paths
