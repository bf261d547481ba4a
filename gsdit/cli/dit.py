"""``gsdit dit pairs``, ``gsdit dit prepare``: GS-DiT training pairs and their latent caches;
``gsdit dit memory``: parameter counts and estimated peak GPU memory of the CogVideoX bases."""

from __future__ import annotations

from pathlib import Path

import typer

from gsdit.cli.options import grouped
from gsdit.dit.pair_options import PairOptions, check_pair_options
from gsdit.errors import InputError
from gsdit.io.atomic import atomic_path
from gsdit.io.outputs import check_output_file, check_writable_dir
from gsdit.pipeline.sizes import parse_size
from gsdit.utils.progress import console, make_progress

__all__ = ["dit_app"]

dit_app = typer.Typer(
    help="GS-DiT data (training pairs, their VAE latents and T5 embeddings) and memory estimates.",
    no_args_is_help=True,
)


@dit_app.command("prepare")
def dit_prepare_cmd(
    pairs: Path = typer.Option(..., help="Folder of NAME/video.mp4, NAME/guidance.mp4, NAME/caption.txt."),
    out: Path = typer.Option(..., help="Cache folder to write (latents and text embeddings)."),
    model: str = typer.Option(
        ..., help="CogVideoX base or GS-DiT directory / hub id whose VAE and T5 encode."
    ),
    frames: int = typer.Option(49, help="Frames per sample (8k+1)."),
    height: int | None = typer.Option(None, help="Resize and crop to this height (default: keep)."),
    width: int | None = typer.Option(None, help="Resize and crop to this width (default: keep)."),
    guidance_source: str = typer.Option("render", help="render, inpaint-a (40% masks) or inpaint-b (grid)."),
    device: str = typer.Option("cpu", help="cpu or cuda."),
    overwrite: bool = typer.Option(False, help="Replace an existing cache."),
) -> None:
    """Encode training pairs once with the VAE and the text encoder, for `gsdit train dit`."""
    from gsdit.dit.data import prepare_dataset  # torch, diffusers: only for this command

    path = prepare_dataset(
        pairs,
        out,
        model,
        num_frames=frames,
        height=height,
        width=width,
        guidance_source=guidance_source,
        device=device,
        overwrite=overwrite,
    )
    console.print(f"dit prepare: cache written to {path}")


@dit_app.command("pairs")
@grouped
def dit_pairs_cmd(
    pairs: PairOptions,
    out: Path = typer.Option(
        ...,
        help="Folder of training pairs to write (NAME/video.mp4, guidance.mp4, caption.txt, coverage.npz).",
    ),
    synth: int = typer.Option(0, help="Number of synthetic pairs (exact tracks; training seeds only)."),
    clips: Path | None = typer.Option(
        None,
        help="Folder of NAME/video.mp4 (or NAME/frames/) [+ depth.npz|npy, tracks.npz, caption.txt].",
    ),
) -> None:
    """Render the pseudo 4D Gaussian field of each clip's frame 0 along the clip's own cameras, so content
    unseen in frame 0 is a hole: GS-DiT's training pairs (guidance with holes, the video as target)."""
    from gsdit.dit.pairs import build_clip_pairs, build_synth_pairs, plan_clip_pairs  # torch-heavy

    if synth <= 0 and clips is None:
        raise InputError("pass --synth N and/or --clips DIR")
    check_pair_options(pairs)
    if synth > 0 and pairs.hw is None:
        raise InputError("--synth needs --size HEIGHTxWIDTH")
    check_writable_dir(out, "--out")
    # Every clip, depth file, existing pair, the depth model and the tracker weights: before any pair.
    plan = plan_clip_pairs(clips, out, pairs) if clips is not None else None
    with make_progress() as progress:
        if synth > 0:
            task = progress.add_task("synthetic pairs", total=synth)
            h, w = pairs.hw
            build_synth_pairs(
                out,
                synth,
                pairs.frames,
                h,
                w,
                pairs.field_from.value,
                backend=pairs.backend.value,
                on_pair=lambda i: progress.update(task, completed=i + 1),
            )
        if plan is not None:
            task = progress.add_task("clip pairs", total=len(plan.todo) + len(plan.done))
            build_clip_pairs(
                clips, out, pairs, plan=plan, on_pair=lambda i: progress.update(task, completed=i + 1)
            )
    console.print(f"dit pairs: written to {out}/ (next: gsdit dit prepare --pairs {out} ...)")


@dit_app.command("memory")
def dit_memory_cmd(
    model: list[str] = typer.Option(["2b"], help="2b, 5b, 1.5-5b or all (repeatable)."),
    frames: int | None = typer.Option(None, help="Frames per video (8k+1; default: the model's native)."),
    size: str | None = typer.Option(
        None, help="HEIGHTxWIDTH (multiples of 16; default: the model's native)."
    ),
    training: bool = typer.Option(True, help="Also estimate a training step (traces a backward pass)."),
    as_json: bool = typer.Option(False, "--json", help="Print the JSON report instead of Markdown tables."),
    out: Path | None = typer.Option(None, help="Also write the JSON report to this file."),
) -> None:
    """Parameters and bytes per component and dtype, and estimated peak GPU memory of each offload mode.

    Builds the published CogVideoX configs on the meta device (no weights, no hub) and traces each stage's
    activations there; nothing is measured (benchmarks/dit_gpu.py measures on a GPU).
    """
    import json

    from gsdit.dit.checks import check_frames, check_size
    from gsdit.dit.memory import model_configs
    from gsdit.dit.memory_configs import MODELS

    names = list(MODELS) if "all" in [m.lower() for m in model] else model
    configs = [model_configs(m, "--model") for m in names]
    if frames is not None:
        check_frames(frames, "--frames")
    hw = parse_size(size)
    if hw is not None:
        check_size(*hw, "--size")
    if out is not None:
        check_output_file(out, "--out", ".json")

    from gsdit.dit.memory_estimate import estimate  # imports diffusers (seconds)
    from gsdit.dit.memory_report import to_markdown

    height, width = hw or (None, None)
    reports = [estimate(c, frames, height, width, training=training) for c in configs]
    text = json.dumps(reports, indent=2)
    if out is not None:
        with atomic_path(out) as tmp:
            tmp.write_text(text + "\n")
    typer.echo(text if as_json else to_markdown(reports))
