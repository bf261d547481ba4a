"""``gsdit trajectory preview|convert|validate``: camera paths drawn, converted between tools, checked."""

from __future__ import annotations

from pathlib import Path

import typer

from gsdit.camera import K_from_fov, preview_trajectory
from gsdit.camera.formats import formats
from gsdit.camera.preview import describe_trajectory
from gsdit.errors import InputError
from gsdit.io.outputs import check_output_file
from gsdit.pipeline.cameras import convert_cameras
from gsdit.pipeline.options import CameraOptions
from gsdit.pipeline.sizes import check_frames, parse_size
from gsdit.pipeline.trajectories import Shot, read_trajectory_file, trajectories_for
from gsdit.utils.progress import console

__all__ = ["trajectory_app"]

trajectory_app = typer.Typer(
    help="Camera trajectories: presets and camera-path files (gsdit's and other tools').",
    no_args_is_help=True,
)

_FROM = typer.Option(None, "--from", help="Input format when it cannot be detected: " + "|".join(formats()))
_CAMERA = typer.Option(None, "--camera", help="One camera of a multi-camera file (ReCamMaster cam01..cam10).")


def _print(text: str) -> None:
    console.print(text, highlight=False, markup=False, emoji=False)


def _shot(frames: int, size: str, fov: float, subject: float) -> Shot:
    check_frames(frames)
    h, w = parse_size(size)
    return Shot(num_frames=frames, K=K_from_fov(w, h, fov), width=w, height=h, subject_depth=subject)


@trajectory_app.command("preview")
def trajectory_preview(
    spec: list[str] = typer.Argument(
        ..., help="Presets (arcball:up-left, dolly-zoom:0.5, ...) or camera-path files"
    ),
    out: Path = typer.Option(..., "--out", help="PNG to write."),
    frames: int = typer.Option(49, help="Frames, for presets and files without a frame count."),
    size: str = typer.Option("320x512", help="HEIGHTxWIDTH of the camera."),
    fov: float = typer.Option(60.0, help="Horizontal field of view in degrees."),
    subject: float = typer.Option(2.0, help="Subject depth in metres (dolly zoom, moves, @subject)."),
    from_format: str | None = _FROM,
    camera: str | None = _CAMERA,
) -> None:
    """Draw camera paths and frustums to a PNG, and print what each camera does."""
    check_output_file(out, "--out")
    shot = _shot(frames, size, fov, subject)
    trajs = trajectories_for(CameraOptions(trajectory=spec, from_format=from_format, camera=camera), shot)
    preview_trajectory(trajs, out, K=shot.K, width=shot.width, height=shot.height)
    for traj in trajs:
        console.print(
            describe_trajectory(traj, shot.K, shot.width, shot.height), highlight=False, markup=False
        )
    console.print(f"wrote {out}")


@trajectory_app.command("convert")
def trajectory_convert(
    inp: Path = typer.Argument(..., metavar="IN", help="Camera-path file (any format gsdit reads)."),
    out: Path = typer.Argument(..., metavar="OUT", help="File to write (format from --to or its name)."),
    from_format: str | None = _FROM,
    to: str | None = typer.Option(
        None, "--to", help="Output format (gsdit, nerfstudio, camera-path, realestate10k)."
    ),
    camera: str | None = _CAMERA,
    frames: int | None = typer.Option(None, help="Fit the path to a clip of N frames (resampled)."),
    size: str | None = typer.Option(None, help="HEIGHTxWIDTH of the clip the path is for (intrinsics)."),
    fov: float = typer.Option(60.0, help="Horizontal field of view of that clip, with --size."),
    subject: float | None = typer.Option(None, help="Its subject depth (m; TrajectoryCrafter)."),
    keep_world: bool = typer.Option(
        False, help="Keep the file's world poses (default: from its 1st camera)."
    ),
) -> None:
    """Convert a camera path between tools, read as `gsdit render --trajectory IN` reads it."""
    shot = None
    if frames is not None or size is not None or subject is not None:
        shot = _shot(frames or 49, size or "320x512", fov, subject)
    opts = CameraOptions(from_format=from_format, camera=camera)
    for path in convert_cameras(inp, out, opts, to=to, shot=shot, keep_world=keep_world):
        console.print(f"wrote {path}")


@trajectory_app.command("validate")
def trajectory_validate(
    path: Path = typer.Argument(..., metavar="FILE", help="Camera-path file (any format gsdit reads)."),
    out: Path | None = typer.Option(None, "--out", help="Preview PNG (default: FILE.preview.png beside it)."),
    from_format: str | None = _FROM,
    camera: str | None = _CAMERA,
    frames: int | None = typer.Option(
        None, help="Frames of the clip (default: the file's; 49 if it has none)."
    ),
    size: str = typer.Option("320x512", help="HEIGHTxWIDTH of the clip."),
    fov: float = typer.Option(60.0, help="Horizontal field of view of the clip in degrees."),
    subject: float = typer.Option(2.0, help="Subject depth in metres (TrajectoryCrafter radius)."),
) -> None:
    """Read FILE as `gsdit render` would, print what it holds and draw it."""
    out = out if out is not None else path.with_name(f"{path.name}.preview.png")
    check_output_file(out, "--out")
    opts = CameraOptions(from_format=from_format, camera=camera)
    try:
        stored = read_trajectory_file(path, None, opts)  # as the file holds them, where it can say
    except InputError:
        stored = None  # a format that needs the clip (TrajectoryCrafter: its depth) to be read at all
    if frames is None and stored and len({len(t) for t in stored}) == 1:
        frames = len(stored[0])
    shot = _shot(frames or 49, size, fov, subject)
    fitted = read_trajectory_file(path, shot, opts)
    for i, traj in enumerate(fitted):
        if stored is not None:
            console.print(f"{path}: {len(stored[i])} frames as stored", highlight=False)
        console.print(
            describe_trajectory(traj, shot.K, shot.width, shot.height), highlight=False, markup=False
        )
    preview_trajectory(fitted, out, K=shot.K, width=shot.width, height=shot.height)
    console.print(
        "conventions: OpenCV axes (x right, y down, z forward), 4x4 camera-to-world poses in metres, K in "
        "continuous pixels (docs/cameras.md)",
        highlight=False,
    )
    console.print(f"valid; preview written to {out}")
