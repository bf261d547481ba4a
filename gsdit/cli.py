"""The ``gsdit`` command line: one typer app.

Every command turns bad input into ``error: <one line>`` on stderr and exit code 2, and writes its
outputs atomically (nothing half-written is left behind).
"""

from __future__ import annotations

import logging
import sys
import time
from enum import Enum
from pathlib import Path

import numpy as np
import typer

from gsdit.errors import InputError
from gsdit.utils.progress import console, err_console, make_progress

__all__ = ["app", "main"]

log = logging.getLogger("gsdit")

app = typer.Typer(
    name="gsdit",
    help="Re-shoot a monocular video with new cameras through pseudo 4D Gaussian fields (GS-DiT).",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)
trajectory_app = typer.Typer(
    help="Camera trajectories: presets and trajectory.json files.", no_args_is_help=True
)
app.add_typer(trajectory_app, name="trajectory")

ARCBALL_DEMO = ["left", "right", "up", "down", "up-left", "up-right", "down-left", "down-right"]


class FieldFrom(str, Enum):
    depth = "depth"
    tracks = "tracks"


class Backend(str, Enum):
    auto = "auto"
    cpu = "cpu"
    torch = "torch"
    gsplat = "gsplat"


def parse_size(text: str | None) -> tuple[int, int] | None:
    """'320x512' → (320, 512) as (height, width)."""
    if text is None:
        return None
    try:
        h, w = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise InputError(f"--size must be HEIGHTxWIDTH such as 320x512, got {text!r}") from None
    if h <= 0 or w <= 0:
        raise InputError(f"--size must be positive, got {text!r}")
    return h, w


def subject_depth(depth: np.ndarray) -> float:  # depth [H, W]
    """The depth of the subject: the median valid depth of the central third of the frame."""
    H, W = depth.shape
    centre = depth[H // 3 : H - H // 3, W // 3 : W - W // 3]
    valid = centre[np.isfinite(centre) & (centre > 0)]
    if valid.size == 0:
        valid = depth[np.isfinite(depth) & (depth > 0)]
    if valid.size == 0:
        raise InputError("depth has no valid value to place the subject (dolly zoom)")
    return float(np.median(valid))


def build_trajectories(specs: list[str], clip) -> list:
    """Parse every ``--trajectory`` (presets, files, or ``input`` = the clip's own cameras)."""
    from gsdit.camera import Trajectory, make_trajectory

    d0 = subject_depth(clip.depth[0]) if clip.depth is not None else None
    out = []
    for spec in specs:
        if spec == "input":
            if clip.c2w is None:
                raise InputError("--trajectory input needs a posed clip (an RGB-D folder or --poses)")
            out.append(Trajectory(c2w=clip.c2w.copy(), mode="global", name="input"))
            continue
        out.append(make_trajectory(spec, clip.num_frames, clip.K, clip.width, clip.height, subject_depth=d0))
    return out


def _setup_logging(verbose: bool) -> None:
    from rich.logging import RichHandler

    logging.basicConfig(
        level=logging.DEBUG if verbose else logging.INFO,
        format="%(message)s",
        handlers=[RichHandler(console=err_console, show_path=False, show_time=False)],
        force=True,
    )
    for noisy in ("numba", "matplotlib", "PIL", "urllib3", "httpx", "filelock"):
        logging.getLogger(noisy).setLevel(logging.WARNING)


@app.callback()
def _root(verbose: bool = typer.Option(False, "--verbose", "-v", help="Debug logging.")) -> None:
    _setup_logging(verbose)


@app.command()
def demo(
    out: Path = typer.Option(Path("outputs/demo"), "--out", help="Output folder."),
    seed: int = typer.Option(0, help="Seed of the synthetic scene."),
    frames: int = typer.Option(49, help="Number of frames (the paper uses 49)."),
    size: str = typer.Option("320x512", help="HEIGHTxWIDTH (the paper uses 320x512)."),
    dolly: float = typer.Option(0.4, help="Dolly-zoom fraction of the subject distance."),
    backend: Backend = typer.Option(Backend.auto, help="Rasterizer backend."),
    overwrite: bool = typer.Option(False, help="Replace a non-gsdit output folder."),
) -> None:
    """Re-shoot a synthetic dynamic scene with the 8 arcball cameras of the paper plus a dolly zoom."""
    from gsdit.camera import make_trajectory
    from gsdit.field import from_depth
    from gsdit.reshoot import reshoot
    from gsdit.synth import make_scene, render_scene, scene_clip

    t0 = time.perf_counter()
    h, w = parse_size(size)
    with make_progress() as progress:
        # 1. The scene, ray cast exactly: frames, metric depth, K, poses, object masks.
        task = progress.add_task("synthesise scene", total=1)
        scene = make_scene(seed=seed, num_frames=frames, height=h, width=w)
        clip = scene_clip(scene, render_scene(scene))
        progress.advance(task)
        # 2. The pseudo 4D Gaussian field from per-frame depth lifting.
        field = from_depth(clip.frames, clip.depth, clip.K)
        # 3. The paper's evaluation cameras: arcball in 8 directions (30°), and a dolly zoom.
        d0 = subject_depth(clip.depth[0])
        specs = [f"arcball:{d}" for d in ARCBALL_DEMO] + [f"dolly-zoom:{dolly}"]
        trajs = [make_trajectory(s, frames, clip.K, w, h, subject_depth=d0) for s in specs]
        # 4. Render every camera and write the output folder.
        result = reshoot(
            clip, field, trajs, out, backend=backend.value, progress=progress, overwrite=overwrite
        )
    _print_cameras(result)
    console.print(
        f"demo: {len(result.cameras)} cameras written to {out}/ in {time.perf_counter() - t0:.1f} s"
    )


def _print_cameras(result) -> None:
    from rich.table import Table

    table = Table(title=f"cameras → {result.out_dir}")
    table.add_column("camera")
    table.add_column("coverage", justify="right")
    table.add_column("seconds", justify="right")
    for cam in result.cameras:
        table.add_row(cam.name, f"{cam.coverage:.3f}", f"{cam.seconds:.1f}")
    console.print(table)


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
    from gsdit.camera import K_from_fov, make_trajectory, preview_trajectory

    h, w = parse_size(size)
    K = K_from_fov(w, h, fov)
    trajs = [make_trajectory(s, frames, K, w, h, subject_depth=subject) for s in spec]
    preview_trajectory(trajs, out, K=K, width=w, height=h)
    console.print(f"wrote {out}")


def main(argv: list[str] | None = None) -> None:
    """Console entry point: runs the app, turning bad input into a one-line error and exit code 2."""
    try:
        app(args=argv, prog_name="gsdit")
    except InputError as e:
        err_console.print(f"[bold red]error:[/] {e}", highlight=False, soft_wrap=True)
        sys.exit(2)
    except KeyboardInterrupt:
        err_console.print("interrupted")
        sys.exit(130)
