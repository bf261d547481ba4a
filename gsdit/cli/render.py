"""``gsdit demo``, ``gsdit render``, ``gsdit generate`` and ``gsdit depth``: thin typer commands over
:mod:`gsdit.pipeline` (options in, a table and a summary line out)."""

from __future__ import annotations

import time
from pathlib import Path

import typer
from rich.table import Table

from gsdit.cli.options import grouped
from gsdit.depth import DEFAULT_DEPTH_MODEL, load_default_depth_model, load_depth, save_depth
from gsdit.errors import InputError
from gsdit.io.outputs import check_output_file, check_writable_dir
from gsdit.pipeline.demo import DemoOptions, run_demo
from gsdit.pipeline.options import (
    CameraOptions,
    ClipOptions,
    DepthOptions,
    EditOptions,
    FieldOptions,
    GenerateOptions,
    OutputOptions,
)
from gsdit.pipeline.render import render
from gsdit.pipeline.reshoot import ReshootResult
from gsdit.pipeline.source import load_source
from gsdit.utils.progress import console, make_progress

__all__ = ["demo_cmd", "render_cmd", "generate_cmd", "depth_cmd", "print_cameras"]


def print_cameras(result: ReshootResult) -> None:
    table = Table(title=f"cameras → {result.out_dir}")
    table.add_column("camera")
    table.add_column("coverage", justify="right")
    table.add_column("seconds", justify="right")
    for cam in result.cameras:
        table.add_row(cam.name, f"{cam.coverage:.3f}", f"{cam.seconds:.1f}")
    console.print(table)


def _report(command: str, result: ReshootResult, t0: float) -> None:
    print_cameras(result)
    seconds = time.perf_counter() - t0
    console.print(f"{command}: {len(result.cameras)} cameras written to {result.out_dir}/ in {seconds:.1f} s")


@grouped
def demo_cmd(opts: DemoOptions) -> None:
    """Re-shoot a synthetic dynamic scene with the 8 arcball cameras of the paper plus a dolly zoom."""
    t0 = time.perf_counter()
    with make_progress() as progress:
        result = run_demo(opts, progress=progress)
    _report("demo", result, t0)


@grouped
def render_cmd(
    clip: ClipOptions,
    depth: DepthOptions,
    field: FieldOptions,
    edit: EditOptions,
    cameras: CameraOptions,
    output: OutputOptions,
) -> None:
    """Render one pseudo 4D Gaussian field of VIDEO along every --trajectory (multi-camera shooting)."""
    t0 = time.perf_counter()
    with make_progress() as progress:
        job = render(clip, depth, field, edit, cameras, output, progress=progress)
    _report("render", job.result, t0)


@grouped
def generate_cmd(
    clip: ClipOptions,
    depth: DepthOptions,
    field: FieldOptions,
    edit: EditOptions,
    cameras: CameraOptions,
    output: OutputOptions,
    gen: GenerateOptions,
) -> None:
    """Render VIDEO along every --trajectory and repair each guidance video with GS-DiT."""
    from gsdit.pipeline.generate import generate  # torch and diffusers: only for this command

    t0 = time.perf_counter()
    with make_progress() as progress:
        job = generate(clip, depth, field, edit, cameras, output, gen, progress=progress)
    _report("generate", job.result, t0)


def depth_cmd(
    video: Path = typer.Argument(..., help="Video file or folder of frames."),
    model: str | None = typer.Option(
        None,
        "--model",
        "-m",
        help=f"transformers depth model: local directory or hub id (default: {DEFAULT_DEPTH_MODEL}).",
    ),
    out: Path = typer.Option(
        ..., "--out", "-o", help="depth.npz / depth.npy, or a folder for 16-bit PNGs (mm)."
    ),
    frames: int | None = typer.Option(None, "--frames", "-n", help="Take at most N frames."),
    stride: int = typer.Option(1, help="Take every STRIDE-th frame."),
    start: int = typer.Option(0, help="First source frame."),
    size: str | None = typer.Option(None, help="Resize and centre-crop to HEIGHTxWIDTH first."),
    pattern: str | None = typer.Option(None, help="Glob for frame files in a folder."),
    kind: str = typer.Option("auto", help="auto, metric, relative-disparity or relative-depth."),
    median_depth: float = typer.Option(2.0, help="Median depth (m) of frame 0 for relative models."),
    device: str = typer.Option("cpu", help="cpu, cuda, cuda:1, ..."),
    batch_size: int = typer.Option(4, help="Frames per model call."),
) -> None:
    """Estimate metric depth for every frame with a depth model and save it for `gsdit render --depth`."""
    if out.suffix:
        check_output_file(out, "--out", (".npz", ".npy"))
    else:
        check_writable_dir(out, "--out")
    if not video.exists():
        raise InputError(f"input video not found: {video}")
    source = model if model is not None else load_default_depth_model(device=device, kind=kind)
    clip = load_source(
        ClipOptions(video=video, frames=frames, stride=stride, start=start, size=size, pattern=pattern)
    )
    d = load_depth(source, clip, kind=kind, median_depth=median_depth, device=device, batch_size=batch_size)
    save_depth(out, d)
    console.print(f"depth: {d.shape[0]} frames {d.shape[2]}x{d.shape[1]} written to {out}")
