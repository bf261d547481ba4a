"""``gsdit trajectory preview``: camera paths and frustums drawn to a PNG."""

from __future__ import annotations

from pathlib import Path

import typer

from gsdit.camera import K_from_fov, make_trajectory, preview_trajectory
from gsdit.io.outputs import check_output_file
from gsdit.pipeline.sizes import check_frames, parse_size
from gsdit.utils.progress import console

__all__ = ["trajectory_app"]

trajectory_app = typer.Typer(
    help="Camera trajectories: presets and trajectory.json files.", no_args_is_help=True
)


@trajectory_app.command("preview")
def trajectory_preview(
    spec: list[str] = typer.Argument(
        ..., help="Presets (arcball:up-left, dolly-zoom:0.5, ...) or trajectory.json"
    ),
    out: Path = typer.Option(..., "--out", help="PNG to write."),
    frames: int = typer.Option(49, help="Frames, for presets."),
    size: str = typer.Option("320x512", help="HEIGHTxWIDTH of the camera, for presets."),
    fov: float = typer.Option(60.0, help="Horizontal field of view in degrees, for presets."),
    subject: float = typer.Option(2.0, help="Subject depth in metres (dolly zoom)."),
) -> None:
    """Draw camera paths and frustums to a PNG."""
    check_frames(frames)
    check_output_file(out, "--out")
    h, w = parse_size(size)
    K = K_from_fov(w, h, fov)
    trajs = [make_trajectory(s, frames, K, w, h, subject_depth=subject) for s in spec]
    preview_trajectory(trajs, out, K=K, width=w, height=h)
    console.print(f"wrote {out}")
