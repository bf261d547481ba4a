"""Training the small CogVideoX VAE as an autoencoder on this CPU (the first half of the GS-DiT trained here).

    python -m gsdit.dit.train_vae --out RUN [--steps N] [--resume] [--set FIELD=VALUE ...]
    gsdit train vae --out RUN [--steps N] [--resume]

``RUN`` defaults to ``~/.cache/gsdit/runs/vae-cpu-small`` (outside the repository). Data
(:mod:`gsdit.dit.vae_data`): sample j is the synthetic scene of seed ``base_seed + j`` (default
``DIT_PAIRS_BASE_SEED`` = 2,000,000: training range, checked by ``check_train_seeds``), 17 frames rendered at
64×96, cropped to 32×48, flipped, time-reversed and, for a quarter of them, holed with black blobs like
guidance renders. Every sample is a new scene. Network (:mod:`gsdit.dit.vae_model`): diffusers'
``AutoencoderKLCogVideoX`` with ``block_channels`` (16, 32, 64) (3 blocks: ×4 spatial, ×4 temporal), 32 latent
channels; ``temporal=2`` with 2 blocks gives ×2 spatial, ×2 temporal (17 frames → 9 latent frames), clips of
2k+1 frames.
Loss per step, on [-1, 1] pixels, of the reconstruction of a posterior draw through the causal chunked VAE:

    L = w_1 |x̂ − x|₁ + w_2 (x̂ − x)² + w_g |∇x̂ − ∇x|₁ + w_kl KL(q(z|x) ‖ N(0, I))     (means over elements)

with ∇ the horizontal and vertical finite differences. AdamW; the learning rate warms up linearly over
``warmup_steps`` and follows a cosine down to ``min_lr_ratio`` × ``lr`` at ``steps``. The forward runs under
bfloat16 autocast (``bf16``; oneDNN/AMX convolutions, ~1.7× faster on an AMX CPU), weights and optimiser in
float32; ``bf16="auto"`` (the default) uses it only where the CPU has native bfloat16 (:func:`cpu_bf16_fast`).
The shipped run (``weights/gsdit-vae-cpu-small.md``): the defaults with ``threads=1``, 2,000 steps in 59 min.

Run folder::

    RUN/config.json                        the resolved VAETrainConfig
    RUN/checkpoints/step-0000200/          model.safetensors, optimizer.pt (optimiser + LR schedule,
                                           tensors only, read with weights_only=True), state.json (step,
                                           elapsed) — :mod:`gsdit.tracking.checkpoints`; newest two kept
    RUN/train_log.csv                      step, loss, l1, mse, grad, kl, psnr_db (training batch),
                                           val_psnr_db (latest validation), lr, elapsed_s (wall),
                                           cpu_s (CPU time of the process, all threads)
    RUN/loss_curve.png
    RUN/vae/                               diffusers AutoencoderKLCogVideoX (save_pretrained, safetensors),
                                           scaling_factor = 1 / std of the validation clips' latents
    RUN/eval.json                          held-out PSNR (seeds eval_first .. eval_first + eval_num − 1 of
                                           0..999), per clip and mean, clean and holed, at 64×96×17

Determinism and resuming: the weights start from ``seed``; the data of step s are a function of (seed, s)
and the posterior draws come from a generator seeded by (seed, s), so the random state of a run *is* its
step, saved in each checkpoint with the model, optimiser and schedule. ``--resume`` continues from the
newest intact checkpoint and gives the same next losses as an uninterrupted run (same torch threads).
Validation (``val_num`` full-size 64×96×17 clips of training-range seeds ``base_seed + 900,000 + k``, never
sampled for training) runs every ``val_every`` steps and does not touch the training state.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import json
import logging
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from gsdit.core.seeds import DIT_PAIRS_BASE_SEED, EVAL_SEEDS, check_train_seeds
from gsdit.dit.vae_data import eval_clip, training_batch
from gsdit.dit.vae_model import (
    build_vae,
    evaluate_heldout,
    init_from_vae,
    latent_scaling_factor,
    psnr,
    reconstruct,
)
from gsdit.errors import InputError
from gsdit.io.atomic import atomic_dir, atomic_path
from gsdit.tracking.checkpoints import list_checkpoints, load_latest_checkpoint, save_checkpoint
from gsdit.tracking.options import check_number
from gsdit.utils.cpu import cpu_bf16_fast
from gsdit.utils.curves import plot_curves
from gsdit.utils.overrides import parse_overrides
from gsdit.utils.progress import make_progress

__all__ = ["VAETrainConfig", "DEFAULT_RUN", "VAL_OFFSET", "cpu_bf16_fast", "train_vae", "main"]

logger = logging.getLogger(__name__)

DEFAULT_RUN = "~/.cache/gsdit/runs/vae-cpu-small"
VAL_OFFSET = 900_000  # validation scenes: base_seed + VAL_OFFSET + k (training samples stay below)
_RUNTIME = ("threads", "save_every", "log_every", "val_every", "stop_after")  # may change on resume
_FIELDS = ["step", "loss", "l1", "mse", "grad", "kl", "psnr_db", "val_psnr_db", "lr", "elapsed_s", "cpu_s"]


@dataclass
class VAETrainConfig:
    """Options of a VAE training run (module docstring); pixel sizes are (height, width)."""

    out: str = DEFAULT_RUN
    steps: int = 2000
    batch: int = 4  # clips per step (≥ 2 keeps torch's CPU convolutions on oneDNN)
    frames: int = 17  # frames of a training clip (temporal·k + 1)
    eval_frames: int = 17  # frames of the validation and held-out clips (temporal·k + 1)
    size: tuple[int, int] = (64, 96)  # rendered frame size
    crop: tuple[int, int] = (32, 48)  # training crop (multiples of 8)
    hole_prob: float = 0.25
    block_channels: tuple[int, ...] = (16, 32, 64)
    layers_per_block: int = 1
    latent_channels: int = 32
    temporal: int = 4  # temporal compression (1, 2 or 4; CogVideoX's is 4)
    norm_groups: int = 8
    lr: float = 1e-3
    min_lr_ratio: float = 0.05
    warmup_steps: int = 50
    weight_decay: float = 0.0
    grad_clip: float = 1.0
    l1_weight: float = 1.0
    mse_weight: float = 1.0
    grad_weight: float = 0.5
    kl_weight: float = 1e-6
    base_seed: int = DIT_PAIRS_BASE_SEED
    seed: int = 0
    val_num: int = 4
    val_every: int = 100
    eval_first: int = 0
    eval_num: int = 16
    save_every: int = 100
    log_every: int = 10
    bf16: bool | str = "auto"  # bfloat16 autocast of the forward (fp32 weights); "auto": where oneDNN has it
    threads: int = 0  # torch CPU threads (0: torch's default)
    stop_after: int = 0  # stop (with a checkpoint) after this many steps of this call; 0: run to `steps`
    init_from: str = ""  # a trained VAE folder to start from (latent channels may widen: init_from_vae)

    def __post_init__(self) -> None:
        what = "VAE training option"
        for name, (integer, lo, lo_open) in _RANGES.items():
            setattr(self, name, check_number(what, name, getattr(self, name), integer, lo, None, lo_open))
        for name in ("hole_prob", "min_lr_ratio"):
            setattr(self, name, check_number(what, name, getattr(self, name), False, 0.0, 1.0))
        if not isinstance(self.init_from, str):
            raise InputError(f"{what} init_from must be a VAE folder path, got {self.init_from!r}")
        if self.init_from and not (Path(self.init_from).expanduser() / "config.json").is_file():
            raise InputError(f"{what} init_from {self.init_from}: not a VAE folder (no config.json)")
        if not isinstance(self.bf16, bool) and self.bf16 != "auto":
            raise InputError(f"{what} bf16 must be true, false or auto, got {self.bf16!r}")
        self.size, self.crop = _pair(what, "size", self.size), _pair(what, "crop", self.crop)
        if self.temporal not in (1, 2, 4):
            raise InputError(f"{what} temporal must be 1, 2 or 4, got {self.temporal!r}")
        need = max(2, self.temporal.bit_length())
        if not isinstance(self.block_channels, list | tuple) or len(self.block_channels) < need:
            raise InputError(
                f"{what} block_channels must be a list of >= {need} channel counts (x{self.temporal} in time)"
            )
        self.block_channels = tuple(
            check_number(what, "block_channels", c, True, 1) for c in self.block_channels
        )
        for name in ("frames", "eval_frames"):
            if (getattr(self, name) - 1) % self.temporal:
                raise InputError(
                    f"{what} {name} must be {self.temporal}k+1 (the VAE compresses time x{self.temporal}), "
                    f"got {getattr(self, name)}"
                )
        factor = 2 ** (len(self.block_channels) - 1)
        for name, (h, w) in (("size", self.size), ("crop", self.crop)):
            if h % factor or w % factor:
                raise InputError(f"{what} {name} {h}x{w} must be multiples of the compression {factor}")
        if self.crop[0] > self.size[0] or self.crop[1] > self.size[1]:
            raise InputError(f"{what} crop {self.crop} must fit in size {self.size}")
        if any(c % self.norm_groups for c in self.block_channels):
            raise InputError(f"{what} block_channels must be multiples of norm_groups={self.norm_groups}")
        if self.steps * self.batch > VAL_OFFSET:
            raise InputError(f"{what} steps x batch must be <= {VAL_OFFSET} (validation seeds lie beyond)")
        check_train_seeds(self.base_seed, VAL_OFFSET + self.val_num)
        if not (EVAL_SEEDS.start <= self.eval_first and self.eval_first + self.eval_num <= EVAL_SEEDS.stop):
            raise InputError(
                f"{what} eval_first..eval_first+eval_num-1 must lie in the held-out seeds "
                f"{EVAL_SEEDS.start}..{EVAL_SEEDS.stop - 1}"
            )


# option: (integer, lower bound, lower bound excluded)
_RANGES: dict[str, tuple[bool, float, bool]] = {
    **{k: (True, 1, False) for k in ("steps", "batch", "frames", "eval_frames", "layers_per_block")},
    "latent_channels": (True, 1, False),
    "temporal": (True, 1, False),
    **{k: (True, 1, False) for k in ("norm_groups", "val_num", "val_every", "eval_num", "save_every")},
    "log_every": (True, 1, False),
    **{k: (True, 0, False) for k in ("warmup_steps", "base_seed", "seed", "eval_first", "threads")},
    "stop_after": (True, 0, False),
    **{k: (False, 0.0, True) for k in ("lr", "grad_clip")},
    **{k: (False, 0.0, False) for k in ("weight_decay", "l1_weight", "mse_weight", "grad_weight")},
    "kl_weight": (False, 0.0, False),
}


def _pair(what: str, name: str, v) -> tuple[int, int]:
    if not isinstance(v, list | tuple) or len(v) != 2:
        raise InputError(f"{what} {name} must be [height, width], got {v!r}")
    return tuple(check_number(what, name, c, True, 8) for c in v)  # type: ignore[return-value]


def _lr_factor(cfg: VAETrainConfig):
    def f(step: int) -> float:  # LambdaLR calls it with the number of steps done
        if step < cfg.warmup_steps:
            return (step + 1) / (cfg.warmup_steps + 1)
        t = min(1.0, (step - cfg.warmup_steps) / max(1, cfg.steps - cfg.warmup_steps))
        return cfg.min_lr_ratio + (1 - cfg.min_lr_ratio) * 0.5 * (1 + math.cos(math.pi * t))

    return f


def _loss(cfg: VAETrainConfig, rec: torch.Tensor, x: torch.Tensor, posterior) -> tuple[torch.Tensor, dict]:
    """The weighted loss of the module docstring and its terms (floats)."""
    d = rec - x
    l1, mse = d.abs().mean(), (d * d).mean()
    grad = (d.diff(dim=-1).abs().mean() + d.diff(dim=-2).abs().mean()) / 2
    kl = 0.5 * (posterior.mean**2 + posterior.var - 1.0 - posterior.logvar).mean()
    loss = cfg.l1_weight * l1 + cfg.mse_weight * mse + cfg.grad_weight * grad + cfg.kl_weight * kl
    terms = {k: float(v.detach()) for k, v in (("l1", l1), ("mse", mse), ("grad", grad), ("kl", kl))}
    return loss, terms


def _val_clips(cfg: VAETrainConfig) -> torch.Tensor:
    seeds = [cfg.base_seed + VAL_OFFSET + k for k in range(cfg.val_num)]
    return torch.from_numpy(np.stack([eval_clip(s, cfg.eval_frames, *cfg.size) for s in seeds]))


@torch.no_grad()
def _validate(vae, clips: torch.Tensor) -> float:
    return float(np.mean([float(psnr(reconstruct(vae, c[None])[0], c[None])[0]) for c in clips]))


def _check_run(cfg: VAETrainConfig, out: Path, resume: bool) -> dict:
    """The config document; InputError when the run folder and ``resume`` disagree (nothing written)."""
    doc = json.loads(json.dumps(dataclasses.asdict(cfg)))
    doc["out"] = str(out)
    skip = _RUNTIME + ("out",)
    same = {k: v for k, v in doc.items() if k not in skip}
    saved = out / "config.json"
    has_ckpt = bool(list_checkpoints(out))
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {out} is a file, not a run folder")
    if resume and not has_ckpt:
        raise InputError(f"--resume: {out} holds no checkpoint to resume")
    if not resume and (has_ckpt or (out / "vae").exists()):
        raise InputError(f"{out} already holds a VAE run; pass --resume to continue it or use a new --out")
    if resume:
        try:
            old = json.loads(saved.read_text())
        except (OSError, ValueError) as e:
            raise InputError(f"{saved}: not a readable run config ({type(e).__name__})") from None
        if not isinstance(old, dict) or {k: v for k, v in old.items() if k not in skip} != same:
            raise InputError(f"{out} holds a run with other options; resume it with the same options")
    return doc


def _write_log(path: Path, rows: list[dict]) -> None:
    with atomic_path(path) as tmp, tmp.open("w", newline="") as f:
        w = csv.DictWriter(f, _FIELDS)
        w.writeheader()
        w.writerows(rows)


def _read_log(path: Path, upto: int) -> list[dict]:
    if not path.is_file():
        return []
    with open(path, newline="") as f:
        return [r for r in csv.DictReader(f) if int(r["step"]) <= upto]


def plot_loss_curve(csv_path: str | Path, png_path: str | Path, title: str = "VAE training") -> Path:
    """Loss, training-batch PSNR and validation PSNR per step, as a PNG."""
    series = [("loss", "loss", True), ("psnr_db", "PSNR of training crops (dB)", False)]
    series.append(("val_psnr_db", "validation PSNR 64x96x17 (dB)", False))
    return plot_curves(csv_path, png_path, series, title)


def train_vae(cfg: VAETrainConfig, resume: bool = False, progress: bool = True) -> Path:
    """Train (``resume``: continue) the run ``cfg.out``; returns the run folder (module docstring)."""
    out = Path(cfg.out).expanduser()
    doc = _check_run(cfg, out, resume)
    if cfg.threads:
        torch.set_num_threads(cfg.threads)
    vae = build_vae(
        cfg.block_channels,
        cfg.layers_per_block,
        cfg.latent_channels,
        cfg.norm_groups,
        cfg.size,
        seed=cfg.seed,
        temporal=cfg.temporal,
    )
    if cfg.init_from and not resume:
        logger.info("starting from %s: %s", cfg.init_from, init_from_vae(vae, cfg.init_from))
    vae.train()
    opt = torch.optim.AdamW(vae.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    sched = torch.optim.lr_scheduler.LambdaLR(opt, _lr_factor(cfg))
    start, elapsed0 = load_latest_checkpoint(out, vae, opt, sched) if resume else (0, 0.0)
    if start:
        logger.info("resuming %s at step %d", out, start)
    out.mkdir(parents=True, exist_ok=True)
    (out / "config.json").write_text(json.dumps(doc, indent=2) + "\n")
    log_path = out / "train_log.csv"
    rows = _read_log(log_path, start) if start else []
    _write_log(log_path, rows)
    val_clips = _val_clips(cfg)
    if rows and start % cfg.val_every:  # the latest validation of the run so far, as logged
        val = float(rows[-1]["val_psnr_db"])
    else:  # a new run, or resuming at a validation step: (re)computed, the same value either way
        val = _validate(vae, val_clips)
    t0 = time.perf_counter() - elapsed0
    cpu0 = time.process_time() - (
        float(rows[-1].get("cpu_s") or 0.0) if rows else 0.0
    )  # CPU seconds of this process
    bf16 = cpu_bf16_fast() if cfg.bf16 == "auto" else cfg.bf16
    window: dict[str, list[float]] = {}
    end = cfg.steps if not cfg.stop_after else min(cfg.steps, start + cfg.stop_after)
    step = start
    with make_progress(disable=not progress) as prog:
        task = prog.add_task("train vae", total=cfg.steps, completed=start)
        while step < end:
            x = torch.from_numpy(
                training_batch(
                    cfg.seed, cfg.base_seed, step * cfg.batch, cfg.batch, cfg.frames, cfg.size, cfg.crop,
                    cfg.hole_prob,
                )
            )  # fmt: skip
            gen = torch.Generator().manual_seed(cfg.seed * 1_000_003 + step)
            with torch.autocast("cpu", dtype=torch.bfloat16, enabled=bf16):
                rec, posterior = reconstruct(vae, x, sample=True, generator=gen)
            rec = rec.float()
            loss, terms = _loss(cfg, rec, x, posterior)
            if not math.isfinite(float(loss.detach())):
                raise RuntimeError(f"non-finite VAE loss at step {step}")
            opt.zero_grad(set_to_none=True)
            loss.backward()
            torch.nn.utils.clip_grad_norm_(vae.parameters(), cfg.grad_clip)
            opt.step()
            sched.step()
            step += 1
            terms.update(loss=float(loss.detach()), psnr_db=float(psnr(rec.detach(), x).mean()))
            for k, v in terms.items():
                window.setdefault(k, []).append(v)
            if step % cfg.val_every == 0 or step == cfg.steps:
                val = _validate(vae, val_clips)
            prog.update(task, advance=1, description=f"train vae loss {terms['loss']:.4f} val {val:.2f} dB")
            if step % cfg.log_every == 0 or step == end:
                row = {k: round(float(np.mean(v)), 6) for k, v in window.items()}
                row.update(step=step, val_psnr_db=round(val, 3), lr=sched.get_last_lr()[0])
                row["elapsed_s"] = round(time.perf_counter() - t0, 1)
                row["cpu_s"] = round(time.process_time() - cpu0, 1)
                rows.append({k: row[k] for k in _FIELDS})
                window = {}
                _write_log(log_path, rows)
            if step % cfg.save_every == 0 or step == end:
                save_checkpoint(out, vae, opt, sched, step, time.perf_counter() - t0)
                plot_loss_curve(log_path, out / "loss_curve.png", f"VAE {out.name}")
    if step == cfg.steps:
        _export(cfg, out, vae, val_clips, step, time.perf_counter() - t0, time.process_time() - cpu0)
    return out


def _export(cfg: VAETrainConfig, out: Path, vae, val_clips, step: int, wall_s: float, cpu_s: float) -> None:
    """RUN/vae/ (diffusers layout, scaling factor set) and RUN/eval.json (held-out PSNR)."""
    vae.eval()
    vae.register_to_config(scaling_factor=round(latent_scaling_factor(vae, val_clips), 6))
    with atomic_dir(out / "vae") as tmp:
        vae.save_pretrained(tmp, safe_serialization=True)
    seeds = range(cfg.eval_first, cfg.eval_first + cfg.eval_num)
    result = evaluate_heldout(vae, seeds, cfg.eval_frames, *cfg.size)
    f = 2 ** (len(cfg.block_channels) - 1)  # spatial compression
    result.update(
        steps=step,
        wall_time_s=round(wall_s, 1),
        cpu_time_s=round(cpu_s, 1),
        parameters=sum(p.numel() for p in vae.parameters()),
        latent_shape=[
            cfg.latent_channels,
            (cfg.eval_frames - 1) // cfg.temporal + 1,
            cfg.size[0] // f,
            cfg.size[1] // f,
        ],
        scaling_factor=float(vae.config.scaling_factor),
        train_config=dataclasses.asdict(cfg),
    )
    with atomic_path(out / "eval.json") as tmp:
        tmp.write_text(json.dumps(result, indent=1) + "\n")
    logger.info("held-out PSNR %.2f dB (holed %.2f dB)", result["mean_psnr_db"], result["mean_psnr_holes_db"])


def resolve_vae_config(overrides: dict | None = None) -> VAETrainConfig:
    """VAETrainConfig from ``overrides`` (FIELD → value); unknown fields are refused."""
    names = {f.name for f in dataclasses.fields(VAETrainConfig)}
    for k in overrides or {}:
        if k not in names:
            raise InputError(f"unknown VAE training option {k!r}; known: {', '.join(sorted(names))}")
    try:
        return VAETrainConfig(**(overrides or {}))
    except TypeError as e:
        raise InputError(f"VAE training options: {e}") from None


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--out", help=f"run folder (default {DEFAULT_RUN})")
    p.add_argument("--steps", type=int, help="optimiser steps of the run (default 2000)")
    p.add_argument("--resume", action="store_true", help="continue the run in --out from its last checkpoint")
    p.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE", help="override an option")
    a = p.parse_args(argv)
    over = parse_overrides(a.set, json_values=True)
    if a.out is not None:
        over["out"] = a.out
    if a.steps is not None:
        over["steps"] = a.steps
    logging.basicConfig(level=logging.INFO)
    try:
        run = train_vae(resolve_vae_config(over), resume=a.resume)
    except InputError as e:
        print(f"error: {e}", file=sys.stderr)
        raise SystemExit(2) from None
    print(f"train vae: run written to {run}/")


if __name__ == "__main__":
    main()
