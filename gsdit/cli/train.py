"""``gsdit train dit``, ``gsdit train vae`` and ``gsdit train tracker``: training runs (resumable)."""

from __future__ import annotations

from pathlib import Path

import typer

from gsdit.errors import InputError
from gsdit.utils.overrides import parse_overrides
from gsdit.utils.progress import console

__all__ = ["train_app"]

train_app = typer.Typer(help="Training: GS-DiT, its VAE and the D3D-PT tracker.", no_args_is_help=True)


@train_app.command("dit")
def train_dit_cmd(
    config: str = typer.Option("tiny-cpu", help="Preset (tiny-cpu, paper) or a YAML/JSON config file."),
    set_: list[str] = typer.Option([], "--set", help="Override a config field: FIELD=VALUE (repeatable)."),
    resume: str | None = typer.Option(None, help="Run folder or checkpoint to continue (same next losses)."),
) -> None:
    """Train GS-DiT with accelerate (`accelerate launch -m gsdit.cli train dit ...` for many GPUs).

    The config fields are listed by `python -m gsdit.dit.train --help`.
    """
    from gsdit.dit.train import train_dit  # torch, diffusers, accelerate: only for this command

    overrides = parse_overrides(set_)
    if resume:
        overrides["resume"] = resume
    run = train_dit(config, overrides)
    console.print(f"train dit: run written to {run}/ (loss curve: {run}/loss_curve.png)")


@train_app.command("tracker")
def train_tracker_cmd(
    config: str = typer.Option("cpu-small", help="Preset: cpu-small (this CPU, ~1 h) or paper (8 GPUs)."),
    data: Path = typer.Option(..., help="Training set folder (written by `gsdit synth dataset`)."),
    out: Path = typer.Option(Path("runs/d3dpt"), help="Run folder; an existing run is resumed."),
    variant: str = typer.Option("d3dpt", help="d3dpt (depth branch) or rgbd_raft (the ablation)."),
    set_: list[str] = typer.Option([], "--set", help="Override an option: FIELD=VALUE (JSON values)."),
) -> None:
    """Train the D3D-PT tracker with accelerate (`accelerate launch -m gsdit.tracking.train` for many GPUs).

    The options are the fields of gsdit.tracking.train.TrainConfig (steps, lr, crop, iters, ...).
    """
    from gsdit.tracking.train import resolve_config, train_tracker  # torch: only for this command

    overrides = parse_overrides(set_, json_values=True)
    if variant not in ("d3dpt", "rgbd_raft"):
        raise InputError(f"--variant must be d3dpt or rgbd_raft, got {variant!r}")
    overrides.update(data=str(data), out=str(out), variant=variant)
    run = train_tracker(resolve_config(config, overrides))
    console.print(
        f"train tracker: run written to {run}/ (weights {run}/final.safetensors, loss curve loss_curve.png)"
    )


@train_app.command("vae")
def train_vae_cmd(
    out: Path | None = typer.Option(
        None, help="Run folder (default ~/.cache/gsdit/runs/vae-cpu-small, outside the repository)."
    ),
    steps: int | None = typer.Option(None, help="Optimiser steps of the run (default 2000)."),
    resume: bool = typer.Option(
        False, "--resume", help="Continue the run in --out from its last checkpoint."
    ),
    set_: list[str] = typer.Option([], "--set", help="Override an option: FIELD=VALUE (JSON values)."),
) -> None:
    """Train the small CogVideoX VAE as an autoencoder on synthetic scenes (this CPU, ~1 h).

    The options are the fields of gsdit.dit.train_vae.VAETrainConfig; the run ends with RUN/vae/
    (diffusers layout) and RUN/eval.json (held-out PSNR).
    """
    from gsdit.dit.train_vae import resolve_vae_config, train_vae  # torch, diffusers: only for this command

    overrides = parse_overrides(set_, json_values=True)
    if out is not None:
        overrides["out"] = str(out)
    if steps is not None:
        overrides["steps"] = steps
    run = train_vae(resolve_vae_config(overrides), resume=resume)
    console.print(f"train vae: run written to {run}/ (VAE {run}/vae, held-out PSNR {run}/eval.json)")
