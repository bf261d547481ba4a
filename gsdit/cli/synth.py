"""``gsdit synth …``: synthetic training data (D3D-PT training sets)."""

from __future__ import annotations

from pathlib import Path

import typer

from gsdit.core.seeds import TRAIN_BASE_SEED, check_train_seeds
from gsdit.errors import InputError
from gsdit.io.outputs import check_writable_dir
from gsdit.pipeline.sizes import check_frames, check_pixels
from gsdit.synth.dataset import write_dataset
from gsdit.utils.progress import console, make_progress

__all__ = ["synth_app", "parse_square_size"]

synth_app = typer.Typer(help="Synthetic scenes with exact ground truth: training sets.", no_args_is_help=True)


def parse_square_size(text: str) -> tuple[int, int]:
    """'256' → (256, 256); '192x256' → (192, 256) as (height, width)."""
    try:
        parts = [int(v) for v in text.lower().split("x")]
    except ValueError:
        raise InputError(f"--size must be N or HEIGHTxWIDTH such as 256 or 192x256, got {text!r}") from None
    if len(parts) == 1:
        parts = parts * 2
    if len(parts) != 2 or min(parts) <= 0:
        raise InputError(f"--size must be N or HEIGHTxWIDTH with positive numbers, got {text!r}")
    return parts[0], parts[1]


@synth_app.command("dataset")
def dataset(
    out: Path = typer.Option(..., "--out", help="Dataset folder (created; an existing one is resumed)."),
    num: int = typer.Option(..., "--num", help="Number of sequences (index 0..NUM-1)."),
    frames: int = typer.Option(24, "--frames", help="Frames per sequence (D3D-PT trains on 24)."),
    size: str = typer.Option("256", "--size", help="Frame size: N (square) or HEIGHTxWIDTH."),
    base_seed: int | None = typer.Option(
        None, "--base-seed", help="Scene seed of sequence 0 (default 1,000,000; seeds 0..999 are held out)."
    ),
    workers: int = typer.Option(2, "--workers", help="Processes (one per core)."),
    shard_size: int = typer.Option(100, "--shard-size", help="Sequences per shard folder."),
) -> None:
    """Write (or resume) a training set of RGB-D sequences with exact dense tracks and visibility."""
    h, w = parse_square_size(size)
    check_pixels(h, w, "--size")
    check_frames(num, "--num")
    check_frames(frames, "--frames")
    for flag, value in (("--workers", workers), ("--shard-size", shard_size)):
        if value < 1:
            raise InputError(f"{flag} must be >= 1, got {value}")
    check_writable_dir(out, "--out")
    seed0 = TRAIN_BASE_SEED if base_seed is None else base_seed
    check_train_seeds(seed0, num)
    with make_progress() as progress:
        task = progress.add_task("synth dataset", total=None)

        def on_done(done: int, total: int) -> None:
            progress.update(task, completed=done, total=total)

        report = write_dataset(
            out,
            num,
            frames=frames,
            height=h,
            width=w,
            base_seed=seed0,
            workers=workers,
            shard_size=shard_size,
            on_done=on_done,
        )
    rate = report.sequences_per_minute
    console.print(
        f"synth dataset: {report.written} written, {report.skipped} already present, "
        f"{len(report.failed)} failed in {report.seconds:.1f} s"
        + (f" ({rate:.1f} sequences/min)" if report.written else "")
        + f"; {out} holds {report.bytes_total / 1e9:.2f} GB"
    )
    for i, err in report.failed:
        console.print(f"  sequence {i} (seed {seed0 + i}) failed: {err}")
    if report.failed:
        raise typer.Exit(1)
