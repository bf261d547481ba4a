"""``gsdit prepare SOURCE --out DIR``: GS-DiT training pairs of a corpus on Ray Data (docs/prepare.md)."""

from __future__ import annotations

import logging
from dataclasses import replace
from pathlib import Path

import typer

from gsdit.cli.options import grouped
from gsdit.dit.pair_options import PairOptions
from gsdit.errors import InputError
from gsdit.utils.progress import console, err_console

__all__ = ["prepare_cmd"]


def _print_summary(result) -> None:
    from rich.table import Table

    s = result.summary
    table = Table(title="prepare: time per stage (summed over workers)", title_justify="left")
    for col in ("stage", "clips", "s / clip", "clips/s per worker"):
        table.add_column(col, justify="right" if col != "stage" else "left")
    for stage, row in s["stages"].items():
        table.add_row(
            stage, str(row["clips"]), f"{row['seconds_per_clip']:.3f}", f"{row['clips_per_s'] or 0:.3f}"
        )
    err_console.print(table)


def _cache(out: Path, cache: Path, model: str, frames: int, device: str) -> Path:
    """The VAE / T5 latent cache of the pairs (gsdit.dit.data.prepare_dataset), rebuilt when pairs changed."""
    from gsdit.dit.data import list_samples, prepare_dataset, read_manifest

    overwrite = False
    if (cache / "manifest.json").is_file():
        names = [s.name for s in list_samples(out)]
        overwrite = [s["name"] for s in read_manifest(cache)["samples"]] != names
    return prepare_dataset(out, cache, model, num_frames=frames, device=device, overwrite=overwrite)


@grouped
def prepare_cmd(
    pairs: PairOptions,
    source: str = typer.Argument(
        ...,
        help="Clips: a folder, a glob ('clips/*.mp4'), a manifest (.jsonl/.csv) or WebDataset shards (.tar).",
    ),
    out: Path = typer.Option(
        ..., "--out", "-o", help="Folder of pairs to write (NAME/video.mp4, guidance.mp4, ...)."
    ),
    resize_mode: str = typer.Option("crop", help="crop, resize or pad (gsdit dit pairs: crop)."),
    depth_model: str | None = typer.Option(None, hidden=True, help="Former name of --depth."),
    weights: Path | None = typer.Option(None, help="D3D-PT weights (default: the shipped d3dpt-cpu-small)."),
    init: str = typer.Option("lk", help="D3D-PT initial tracks: lk or cotracker3 (--init-weights)."),
    init_weights: Path | None = typer.Option(None, help="CoTracker3 checkpoint for --init cotracker3."),
    init_stride: int | None = typer.Option(None, help="Grid spacing (px) of the initial tracks."),
    crf: int = typer.Option(12, help="H.264 quality (0..51) of video.mp4 and guidance.mp4."),
    stage: list[str] = typer.Option(
        [],
        "--stage",
        help="Resources of one step, repeatable: STAGE:cpus=N,gpus=N|auto,workers=N,batch=N "
        "(STAGE: decode, depth, track, render, write), e.g. track:gpus=1,workers=8.",
    ),
    address: str | None = typer.Option(
        None, help="Ray cluster: auto, HOST:PORT or ray://HOST:PORT (default: an embedded local Ray)."
    ),
    num_cpus: int | None = typer.Option(None, help="CPUs of the embedded Ray (default: this machine's)."),
    retry_failed: bool = typer.Option(
        False, help="Try again the clips that failed before with the same inputs."
    ),
    progress: bool = typer.Option(True, help="Ray Data's progress bars, one per step."),
    cache: Path | None = typer.Option(None, help="Also write the VAE/T5 latent cache of the pairs here."),
    cache_model: str | None = typer.Option(None, help="CogVideoX base or GS-DiT dir / hub id for --cache."),
    cache_device: str = typer.Option("cpu", help="Device of --cache's encoders."),
) -> None:
    """Decode, depth, D3D-PT tracks of frame 0, field, guidance render and the pair of every clip, on Ray:
    the pairs of gsdit dit pairs --clips (the same steps and, for the same flags, the same files).

    Resumable (a rerun skips done clips), fault-isolated (a bad clip is a line of OUT/failures.jsonl).
    Exit codes: 0 every clip has its pair; 1 some clips failed (OUT/failures.jsonl); 2 bad input.
    """
    from gsdit.prepare import PrepareConfig, prepare

    if (cache is None) != (cache_model is None):
        raise InputError("--cache DIR and --cache-model MODEL go together")
    if cache is not None:
        from gsdit.io.outputs import check_writable_dir

        check_writable_dir(cache, "--cache")
    if depth_model is not None:
        if pairs.depth is not None:
            raise InputError("--depth-model is the former name of --depth: give one of them")
        pairs = replace(pairs, depth=depth_model)
    if pairs.size is not None and pairs.size.strip().lower() == "keep":
        pairs = replace(pairs, size=None)
    cfg = PrepareConfig(
        pair=pairs,
        resize_mode=resize_mode,
        weights=None if weights is None else str(weights),
        init=init,
        init_weights=None if init_weights is None else str(init_weights),
        init_stride=init_stride,
        crf=crf,
    )
    verbose = logging.getLogger("gsdit").isEnabledFor(logging.DEBUG)
    try:
        result = prepare(
            source,
            out,
            cfg,
            stage,
            address=address,
            num_cpus=num_cpus,
            retry_failed=retry_failed,
            progress=progress,
            verbose=verbose,
            say=lambda msg: err_console.print(msg, highlight=False, markup=False),
        )
    except InputError:
        raise
    except Exception as e:  # the cluster or the job itself failed: what is written stays valid
        from ray.exceptions import RayError

        if not isinstance(e, RayError):
            raise
        msg = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        err_console.print(
            f"error: the Ray job failed ({msg}); rerun to resume", highlight=False, markup=False
        )
        raise typer.Exit(1) from None
    if not result.nothing_to_do:
        _print_summary(result)
        s = result.summary
        console.print(
            f"prepare: {result.done} done, {result.skipped} skipped (done before), {result.failed} failed"
            f"{f', {result.skipped_failed} failed before' if result.skipped_failed else ''}"
            f" in {s['wall_s']:.1f} s ({s['clips_per_s'] or 0:.3f} clips/s); {out}/summary.json"
            + (f", {out}/failures.jsonl" if result.failures else ""),
            highlight=False,
        )
    if cache is not None and result.done + result.skipped == 0:
        err_console.print("prepare: no pairs, so no latent cache", highlight=False)
    elif cache is not None:
        path = _cache(out, cache, cache_model, pairs.frames, cache_device)
        console.print(f"prepare: latent cache in {path}", highlight=False)
    raise typer.Exit(result.exit_code)
