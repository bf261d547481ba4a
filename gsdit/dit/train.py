"""GS-DiT training with accelerate: one process or many (DDP, DeepSpeed ZeRO-2, FSDP).

``train_dit(config, overrides) -> run folder``. Launch on several GPUs with one of the accelerate configs in
``configs/dit/``::

    accelerate launch --config_file configs/dit/accelerate_deepspeed_zero2.yaml \\
        -m gsdit.dit.train --config paper --set base_model=THUDM/CogVideoX-2b --set data_dir=DATA

Each step (GS-DiT §3.3): x_0 ~ q(x_0 | video) from the cached VAE posterior, ε ~ N(0, I), t ~ U{0..N−1},
z_t = √ᾱ_t x_0 + √(1−ᾱ_t) ε, prediction D([z_t, g], c, t) with the cached guidance latents g and T5
embedding c (the empty prompt with probability ``caption_dropout``), loss of the scheduler's objective
(:func:`gsdit.dit.model.diffusion_loss`).

Run folder::

    RUN/config.yaml                       the resolved TrainConfig
    RUN/base/                             tiny random base (only when base_model is None)
    RUN/data/                             synthetic toy samples (only when no data is given)
    RUN/cache/                            prepare_dataset output (unless cache_dir is given)
    RUN/checkpoints/checkpoint-0000100/   accelerate state (model safetensors, optimiser, LR scheduler, RNG;
                                          read with weights_only=True) + train_state.json, ema.safetensors
    RUN/logs/train_log.csv                step, loss, lr, grad_norm, elapsed_s, samples_per_s
    RUN/logs/tensorboard/                 when tensorboard is installed
    RUN/loss_curve.png
    RUN/final/                            the GS-DiT checkpoint (EMA weights when ema is on)
    RUN/final_eval.json                   loss of final/ on fixed (t, noise) with the guidance vs. zeroed
    RUN/sample.mp4                        [guidance | generated | original] of the first sample

Resuming (``resume=RUN`` or a checkpoint folder) restores everything a step depends on: weights, optimiser
and LR-scheduler state, EMA, RNG states and the data position. Noise, timesteps, posterior draws and caption
dropout come from a generator seeded by (seed, process, micro-step) and the data order is a function of
(seed, epoch), so the resumed run's next losses equal those of an uninterrupted run.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import json
import logging
import math
import shutil
import sys
import time
from pathlib import Path

import numpy as np
import torch

from gsdit.dit.config import TrainConfig, dump_config, load_config
from gsdit.errors import InputError
from gsdit.utils.curves import plot_curves
from gsdit.utils.overrides import parse_overrides

__all__ = ["train_dit", "resolve_run", "plot_loss_curve", "main"]

logger = logging.getLogger(__name__)

_CSV_FIELDS = ["step", "loss", "lr", "grad_norm", "elapsed_s", "samples_per_s"]


class _TrainState:
    """Position of the run, saved with each checkpoint as JSON (:func:`_save_run_state`)."""

    def __init__(self) -> None:
        self.global_step = 0  # optimiser steps done
        self.micro_step = 0  # micro-batches done (per process)

    def state_dict(self) -> dict:
        return {"global_step": self.global_step, "micro_step": self.micro_step}

    def load_state_dict(self, d: dict) -> None:
        self.global_step, self.micro_step = int(d["global_step"]), int(d["micro_step"])


STATE_FILE = "train_state.json"  # position of the run (+ the EMA's scalars), per checkpoint
EMA_FILE = "ema.safetensors"  # the EMA's shadow parameters


def _save_run_state(folder: Path, state: _TrainState, ema) -> None:
    """The run position and the EMA beside accelerate's state, as JSON and safetensors (no pickle).

    accelerate pickles objects registered with ``register_for_checkpointing`` and reads them back with
    ``weights_only=False``; keeping them out of it means resuming never unpickles anything (accelerate
    reads its own files with ``weights_only=True``).
    """
    from safetensors.torch import save_file

    doc = {"format": "gsdit-dit-train-state", "version": 1, **state.state_dict()}
    if ema is not None:
        sd = dict(ema.state_dict())
        shadow = sd.pop("shadow_params")
        save_file(
            {f"shadow.{i:05d}": t.detach().cpu().contiguous() for i, t in enumerate(shadow)},
            folder / EMA_FILE,
        )
        doc["ema"] = sd
    (folder / STATE_FILE).write_text(json.dumps(doc, indent=1) + "\n")


def _load_run_state(folder: Path, state: _TrainState, ema, device) -> None:
    """Inverse of :func:`_save_run_state`; a one-line :class:`InputError` if the files are not there."""
    from safetensors.torch import load_file

    f = folder / STATE_FILE
    if not f.is_file():
        raise InputError(
            f"resume: {folder} has no {STATE_FILE} (a checkpoint of an older gsdit, whose run state is "
            "pickled; it is not resumed, to avoid unpickling)"
        )
    try:
        doc = json.loads(f.read_text())
        state.load_state_dict(doc)
    except (ValueError, KeyError, TypeError) as e:
        raise InputError(f"resume: cannot read {f} ({type(e).__name__}: {e})") from None
    if ema is None:
        return
    if "ema" not in doc or not (folder / EMA_FILE).is_file():
        raise InputError(f"resume: {folder} holds no EMA state, but ema is on")
    tensors = load_file(str(folder / EMA_FILE))
    shadow = [tensors[f"shadow.{i:05d}"].to(device) for i in range(len(tensors))]
    if len(shadow) != len(ema.shadow_params) or any(
        a.shape != b.shape for a, b in zip(shadow, ema.shadow_params, strict=True)
    ):
        raise InputError(f"resume: {folder / EMA_FILE} does not match the model's parameters")
    ema.load_state_dict({**doc["ema"], "shadow_params": shadow})


def _step_generator(seed: int, process: int, micro_step: int) -> torch.Generator:
    """The generator of one micro-step: a pure function of (seed, process, micro_step)."""
    return torch.Generator().manual_seed((seed * 1_000_003 + process * 7_919 + micro_step) % (2**63))


def resolve_run(cfg: TrainConfig) -> tuple[Path, Path | None]:
    """(run folder, checkpoint to resume or None) of a config."""
    if cfg.resume:
        p = Path(cfg.resume)
        if p.name.startswith("checkpoint-") and p.is_dir():
            return p.parent.parent, p
        ckpts = sorted((p / "checkpoints").glob("checkpoint-*")) if (p / "checkpoints").is_dir() else []
        ckpts = [c for c in ckpts if not c.name.endswith(".partial")]
        if not ckpts:
            raise InputError(f"resume={cfg.resume}: no checkpoints/checkpoint-* folder there")
        return p, ckpts[-1]
    name = cfg.run_name or f"{cfg.preset_name}-{time.strftime('%Y%m%d-%H%M%S')}"
    run = Path(cfg.output_dir) / name
    if (run / "checkpoints").is_dir() and any((run / "checkpoints").iterdir()):
        raise InputError(f"run folder {run} already has checkpoints; pass resume={run} to continue it")
    return run, None


def _components_source(base: str) -> str:
    """Where the VAE / T5 / tokenizer / scheduler of a base or GS-DiT checkpoint live."""
    from gsdit.dit.checkpoint import read_meta

    meta = read_meta(base)
    if meta is not None and not (Path(base) / "model_index.json").is_file():
        if meta.base_model is None:
            raise InputError(f"{base}: transformer-only GS-DiT checkpoint without base_model")
        return meta.base_model
    return base


def _load_scheduler(source: str):
    import diffusers

    cfg = diffusers.CogVideoXDDIMScheduler.load_config(source, subfolder="scheduler")
    cls = getattr(diffusers, cfg.get("_class_name", "CogVideoXDDIMScheduler"))
    return cls.from_pretrained(source, subfolder="scheduler")


def _read_csv(path: Path) -> list[dict]:
    if not path.is_file():
        return []
    with path.open() as f:
        return list(csv.DictReader(f))


def _write_csv(path: Path, rows: list[dict]) -> None:
    from gsdit.io.atomic import atomic_path

    with atomic_path(path) as tmp, tmp.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=_CSV_FIELDS)
        w.writeheader()
        w.writerows(rows)


def plot_loss_curve(csv_path: str | Path, png_path: str | Path, title: str = "GS-DiT training loss") -> Path:
    """Loss per optimiser step (thin) and its running mean over ~5% of the run, log scale, as a PNG."""
    return plot_curves(csv_path, png_path, [("loss", "diffusion loss", True)], title, xlabel="optimiser step")


def _make_optimizer(cfg: TrainConfig, params):
    kw = dict(
        lr=cfg.learning_rate,
        betas=(cfg.adam_beta1, cfg.adam_beta2),
        weight_decay=cfg.adam_weight_decay,
        eps=cfg.adam_epsilon,
    )
    if cfg.use_8bit_adam:
        try:
            import bitsandbytes as bnb
        except ImportError:
            raise InputError("use_8bit_adam=True needs bitsandbytes (pip install bitsandbytes)") from None
        return bnb.optim.AdamW8bit(params, **kw)
    return torch.optim.AdamW(params, **kw)


def _check_inputs(cfg: TrainConfig) -> None:
    """Bad input fails before anything is written."""
    if cfg.use_8bit_adam:
        try:
            import bitsandbytes  # noqa: F401
        except ImportError:
            raise InputError("use_8bit_adam=True needs bitsandbytes (pip install bitsandbytes)") from None
    if cfg.data_dir is not None and not Path(cfg.data_dir).is_dir():
        raise InputError(f"data_dir {cfg.data_dir} is not a directory")
    has_cache = cfg.cache_dir is not None and (Path(cfg.cache_dir) / "manifest.json").is_file()
    if cfg.cache_dir is not None and cfg.data_dir is None and not has_cache:
        raise InputError(f"cache_dir {cfg.cache_dir} holds no manifest.json and no data_dir is given")
    if cfg.base_model is not None and cfg.data_dir is None and not has_cache and cfg.resume is None:
        raise InputError("no data: set data_dir (samples) or cache_dir (a prepare_dataset cache)")
    if cfg.base_model and cfg.base_model.startswith(("/", ".")) and not Path(cfg.base_model).exists():
        raise InputError(f"base_model {cfg.base_model} does not exist")


def _prepare_data(cfg: TrainConfig, run: Path, base: str, accelerator) -> Path:
    """The latent cache of the run, made on the main process if missing."""
    from gsdit.dit.data import prepare_dataset, write_synthetic_pairs

    cache = Path(cfg.cache_dir) if cfg.cache_dir else run / "cache"
    if accelerator.is_main_process:
        pairs = Path(cfg.data_dir) if cfg.data_dir else None
        if pairs is None and not (cache / "manifest.json").is_file():
            if cfg.base_model is not None:  # checked up front, unless a resumed run lost its cache
                raise InputError("no data: set data_dir (samples) or cache_dir (a prepare_dataset cache)")
            pairs = run / "data"
            if not (pairs / ".complete").is_file():
                logger.warning("no data_dir given: training on %d synthetic toy clips", cfg.synthetic_samples)
                write_synthetic_pairs(
                    pairs, cfg.synthetic_samples, cfg.height, cfg.width, cfg.num_frames, seed=cfg.seed
                )
                (pairs / ".complete").touch()
        if pairs is not None:
            cuda = accelerator.device.type == "cuda"
            prepare_dataset(
                pairs,
                cache,
                _components_source(base),
                height=cfg.height,
                width=cfg.width,
                num_frames=cfg.num_frames,
                guidance_source=cfg.guidance_source,
                guidance_encoding=cfg.guidance_encoding,
                mask_ratio=cfg.mask_ratio,
                mask_cell=cfg.mask_cell,
                grid_cell=cfg.grid_cell,
                seed=cfg.seed,
                device=accelerator.device,
                dtype=torch.bfloat16 if cuda and cfg.mixed_precision == "bf16" else torch.float32,
            )
    accelerator.wait_for_everyone()
    return cache


def _check_cache(cfg: TrainConfig, manifest: dict) -> None:
    s = manifest["settings"]
    want = dict(
        height=cfg.height,
        width=cfg.width,
        num_frames=cfg.num_frames,
        guidance_encoding=cfg.guidance_encoding,
        guidance_source=cfg.guidance_source,
    )
    got = dict(
        height=manifest["height"],
        width=manifest["width"],
        num_frames=s["num_frames"],
        guidance_encoding=s["guidance_encoding"],
        guidance_source=s["guidance_source"],
    )
    bad = {k: (want[k], got[k]) for k in want if want[k] != got[k]}
    if bad:
        raise InputError(f"latent cache does not match the config (config, cache): {bad}")


def train_dit(config: str | Path | TrainConfig = "tiny-cpu", overrides: dict | None = None) -> Path:
    """Train GS-DiT; returns the run folder (module docstring). ``config``: preset, file or TrainConfig."""
    from accelerate import Accelerator
    from accelerate.utils import DistributedType, ProjectConfiguration, broadcast_object_list, set_seed
    from diffusers.optimization import get_scheduler
    from diffusers.training_utils import EMAModel

    from gsdit.dit.checkpoint import load_gsdit_transformer
    from gsdit.dit.data import CachedGuidanceDataset, EpochSampler
    from gsdit.dit.guidance import sample_video_latents
    from gsdit.dit.model import (
        add_noise,
        diffusion_loss,
        gsdit_forward,
        pad_front,
        rotary_embeddings,
        temporal_padding,
    )

    cfg = load_config(config, overrides)
    _check_inputs(cfg)

    # 1. Accelerator and run folder
    accelerator = Accelerator(
        gradient_accumulation_steps=cfg.gradient_accumulation_steps,
        mixed_precision=cfg.mixed_precision,
        project_config=ProjectConfiguration(project_dir=cfg.output_dir),
    )
    run, resume_from = resolve_run(cfg)
    run = Path(broadcast_object_list([str(run)])[0]) if accelerator.num_processes > 1 else run
    if resume_from is not None:
        _check_resume_config(cfg, run)
    if accelerator.distributed_type == DistributedType.FSDP and cfg.ema:
        raise InputError("ema=True is not supported with FSDP (parameters are sharded); use DDP or ZeRO-2")
    if accelerator.is_main_process:
        (run / "logs").mkdir(parents=True, exist_ok=True)
        if resume_from is None:
            (run / "config.yaml").write_text(dump_config(cfg))
    set_seed(cfg.seed)

    # 2. Base model: a given one, or tiny random components made by this run
    if cfg.base_model is None:
        from gsdit.dit.tiny import TinySpec, save_tiny_base

        base = str(run / "base")
        if accelerator.is_main_process and not (run / "base" / "model_index.json").is_file():
            spec = TinySpec(
                num_layers=cfg.tiny_num_layers,
                sample_height=cfg.height // 8,
                sample_width=cfg.width // 8,
                sample_frames=cfg.num_frames,
            )
            save_tiny_base(run / "base", spec, seed=cfg.seed)
        accelerator.wait_for_everyone()
    else:
        base = cfg.base_model

    # 3. Data: latents and T5 embeddings, cached once
    cache = _prepare_data(cfg, run, base, accelerator)
    dataset = CachedGuidanceDataset(cache)
    _check_cache(cfg, dataset.manifest)
    if len(dataset) < cfg.train_batch_size * accelerator.num_processes:
        raise InputError(
            f"{len(dataset)} samples cannot fill a batch of {cfg.train_batch_size} on "
            f"{accelerator.num_processes} processes"
        )
    sampler = EpochSampler(len(dataset), cfg.seed)
    loader = torch.utils.data.DataLoader(
        dataset,
        batch_size=cfg.train_batch_size,
        sampler=sampler,
        num_workers=cfg.dataloader_num_workers,
        drop_last=True,
    )

    # 4. Model (widened, zero-initialised guidance weights), optimiser, LR schedule, EMA
    from gsdit.dit.checkpoint import read_meta

    transformer, meta = load_gsdit_transformer(base)
    if read_meta(base) is not None and meta.guidance_encoding != cfg.guidance_encoding:
        raise InputError(
            f"checkpoint {base} was trained with guidance_encoding={meta.guidance_encoding!r}, "
            f"config says {cfg.guidance_encoding!r}"
        )
    meta.guidance_encoding = cfg.guidance_encoding
    scheduler = _load_scheduler(_components_source(base))
    transformer.train()
    if cfg.gradient_checkpointing:
        transformer.enable_gradient_checkpointing()
    tcfg = transformer.config
    optimizer = _make_optimizer(cfg, [p for p in transformer.parameters() if p.requires_grad])
    lr_scheduler = get_scheduler(
        cfg.lr_scheduler,
        optimizer=optimizer,
        num_warmup_steps=cfg.lr_warmup_steps * accelerator.num_processes,
        num_training_steps=cfg.max_train_steps * accelerator.num_processes,
    )
    ema = EMAModel(transformer.parameters(), decay=cfg.ema_decay) if cfg.ema else None
    transformer, optimizer, loader, lr_scheduler = accelerator.prepare(
        transformer, optimizer, loader, lr_scheduler
    )
    state = _TrainState()
    if ema is not None:
        ema.to(accelerator.device)

    # 5. Resume
    log_csv = run / "logs" / "train_log.csv"
    rows: list[dict] = []
    if resume_from is not None:
        logger.info("resuming from %s", resume_from)
        accelerator.load_state(str(resume_from))
        _load_run_state(resume_from, state, ema, accelerator.device)
        rows = [r for r in _read_csv(log_csv) if int(r["step"]) <= state.global_step]
    if accelerator.is_main_process:
        _write_csv(log_csv, rows)
    tb = None
    if cfg.tensorboard and accelerator.is_main_process:
        try:
            from torch.utils.tensorboard import SummaryWriter

            tb = SummaryWriter(str(run / "logs" / "tensorboard"))
        except ImportError:
            logger.info("tensorboard not installed: logging to CSV only")

    # 6. Train
    device = accelerator.device
    alphas_cumprod = scheduler.alphas_cumprod.to(torch.float32)
    n_train_t = scheduler.config.num_train_timesteps
    pred_type = scheduler.config.prediction_type
    scaling = float(dataset.manifest["scaling_factor"])
    empty = dataset.empty_prompt_embeds.to(device)
    lat_t, lat_h, lat_w = (dataset.manifest["latent_frames"], cfg.height // 8, cfg.width // 8)
    n_pad = temporal_padding(tcfg, lat_t)  # CogVideoX 1.5: repeat the first latent frame so p_t divides T
    rotary = rotary_embeddings(tcfg, n_pad + lat_t, lat_h, lat_w, device=device)
    use_ofs = bool(getattr(tcfg, "ofs_embed_dim", None))
    steps_per_epoch = len(loader)
    global_batch = cfg.train_batch_size * accelerator.num_processes * cfg.gradient_accumulation_steps
    logger.info(
        "training %s: %d samples, global batch %d, %d steps, %s",
        run.name,
        len(dataset),
        global_batch,
        cfg.max_train_steps,
        accelerator.distributed_type,
    )
    t_start = time.time()
    start_step = state.global_step
    t_last, step_losses = time.time(), []
    grad_norm = float("nan")
    done = state.global_step >= cfg.max_train_steps
    while not done:
        epoch, skip = divmod(state.micro_step, steps_per_epoch)
        sampler.epoch = epoch
        batches = accelerator.skip_first_batches(loader, skip) if skip else loader
        for batch in batches:
            gen = _step_generator(cfg.seed, accelerator.process_index, state.micro_step)
            with accelerator.accumulate(transformer):
                posterior = batch["posterior"].float().cpu()  # draws come from the CPU generator
                g = batch["guidance"].to(device, torch.float32)
                text = batch["prompt_embeds"].to(device, torch.float32)
                b = posterior.shape[0]
                x0 = pad_front(sample_video_latents(posterior, scaling, gen, cfg.sample_posterior), n_pad).to(
                    device
                )
                g = pad_front(g, n_pad)
                drop = torch.rand(b, generator=gen) < cfg.caption_dropout
                if drop.any():
                    text = torch.where(drop.to(device)[:, None, None], empty.to(text.dtype)[None], text)
                t = torch.randint(0, n_train_t, (b,), generator=gen)
                noise = torch.randn(x0.shape, generator=gen).to(device)
                a_t = alphas_cumprod[t].to(device)
                z_t = add_noise(x0, noise, a_t)
                pred = gsdit_forward(transformer, z_t, g, text, t.to(device), rotary, use_ofs=use_ofs)
                loss = diffusion_loss(pred, x0, noise, z_t, a_t, pred_type).mean()
                accelerator.backward(loss)
                if accelerator.sync_gradients and cfg.max_grad_norm > 0:
                    gn = accelerator.clip_grad_norm_(transformer.parameters(), cfg.max_grad_norm)
                    grad_norm = float(gn) if gn is not None else float("nan")  # DeepSpeed may not report it
                optimizer.step()
                lr_scheduler.step()
                optimizer.zero_grad(set_to_none=True)
            state.micro_step += 1
            step_losses.append(loss.detach())
            if not accelerator.sync_gradients:
                continue
            # one optimiser step done
            state.global_step += 1
            if ema is not None:
                ema.step(accelerator.unwrap_model(transformer).parameters())
            step_loss = accelerator.gather(torch.stack(step_losses).mean()[None]).mean().item()
            step_losses = []
            if not math.isfinite(step_loss):
                raise RuntimeError(f"loss became {step_loss} at step {state.global_step}")
            if state.global_step % cfg.log_every == 0 or state.global_step == cfg.max_train_steps:
                now = time.time()
                row = dict(
                    step=state.global_step,
                    loss=f"{step_loss:.8g}",
                    lr=f"{lr_scheduler.get_last_lr()[0]:.6g}",
                    grad_norm=f"{grad_norm:.6g}",
                    elapsed_s=f"{now - t_start:.3f}",
                    samples_per_s=f"{global_batch * cfg.log_every / max(now - t_last, 1e-9):.3f}",
                )
                t_last = now
                if accelerator.is_main_process:
                    with log_csv.open("a", newline="") as f:
                        csv.DictWriter(f, fieldnames=_CSV_FIELDS).writerow(row)
                    if tb is not None:
                        tb.add_scalar("train/loss", step_loss, state.global_step)
                        tb.add_scalar("train/lr", float(row["lr"]), state.global_step)
            if state.global_step % cfg.checkpointing_steps == 0 or state.global_step == cfg.max_train_steps:
                _save_checkpoint(accelerator, run, state, ema, cfg.checkpoints_total_limit)
            if state.global_step >= cfg.max_train_steps:
                done = True
                break
            if cfg.stop_after_steps is not None and state.global_step - start_step >= cfg.stop_after_steps:
                if state.global_step % cfg.checkpointing_steps:
                    _save_checkpoint(accelerator, run, state, ema, cfg.checkpoints_total_limit)
                logger.info(
                    "stopping at step %d (stop_after_steps); resume=%s continues", state.global_step, run
                )
                if tb is not None:
                    tb.close()
                accelerator.end_training()
                return run

    # 7. Export the GS-DiT checkpoint, the loss curve and a sample
    accelerator.wait_for_everyone()
    full_state = accelerator.get_state_dict(transformer)
    if accelerator.is_main_process:
        export = _export(cfg, run, accelerator.unwrap_model(transformer), full_state, ema, meta, base)
        if _read_csv(log_csv):
            plot_loss_curve(log_csv, run / "loss_curve.png", title=f"GS-DiT {run.name}")
        _final_eval(run, export, dataset, scheduler, n_pad, rotary_embeddings, device)
        if cfg.final_sample:
            _final_sample(cfg, run, export, base)
        if tb is not None:
            tb.close()
        logger.info("run %s done in %.1f s", run, time.time() - t_start)
    accelerator.wait_for_everyone()
    accelerator.end_training()
    return run


def _check_resume_config(cfg: TrainConfig, run: Path) -> None:
    """A resumed run must keep everything its trajectory depends on (RESUMABLE_CHANGES may differ)."""
    from gsdit.dit.config import RESUMABLE_CHANGES

    saved_file = run / "config.yaml"
    if not saved_file.is_file():
        return
    saved = load_config(saved_file)
    diff = {
        f.name: (getattr(saved, f.name), getattr(cfg, f.name))
        for f in dataclasses.fields(TrainConfig)
        if f.name not in RESUMABLE_CHANGES and getattr(saved, f.name) != getattr(cfg, f.name)
    }
    if diff:
        raise InputError(f"resume={run}: config differs from the run's config.yaml (run, now): {diff}")


def _save_checkpoint(accelerator, run: Path, state: _TrainState, ema, limit: int | None) -> None:
    """accelerate state and :func:`_save_run_state` into checkpoints/checkpoint-STEP, written under a
    .partial name then renamed."""
    step = state.global_step
    ckpts = run / "checkpoints"
    final = ckpts / f"checkpoint-{step:07d}"
    tmp = ckpts / f"checkpoint-{step:07d}.partial"
    if accelerator.is_main_process:
        shutil.rmtree(tmp, ignore_errors=True)
        tmp.mkdir(parents=True)
    accelerator.wait_for_everyone()
    accelerator.save_state(str(tmp))
    if accelerator.is_main_process:
        _save_run_state(tmp, state, ema)
    accelerator.wait_for_everyone()
    if accelerator.is_main_process:
        shutil.rmtree(final, ignore_errors=True)
        tmp.rename(final)
        if limit is not None:
            for old in sorted(p for p in ckpts.glob("checkpoint-*") if not p.name.endswith(".partial"))[
                :-limit
            ]:
                shutil.rmtree(old, ignore_errors=True)
        logger.info("saved %s", final)
    accelerator.wait_for_everyone()


def _export(cfg: TrainConfig, run: Path, unwrapped, full_state: dict, ema, meta, base: str):
    """Write RUN/final (EMA weights if kept); returns the exported transformer."""
    from diffusers import CogVideoXTransformer3DModel

    from gsdit.dit.checkpoint import write_meta
    from gsdit.dit.widen import install_guidance_projection
    from gsdit.io.atomic import atomic_dir

    export = CogVideoXTransformer3DModel.from_config(unwrapped.config)
    install_guidance_projection(export, meta.base_in_channels)
    export.load_state_dict({k: v.detach().float().cpu() for k, v in full_state.items()}, strict=True)
    if ema is not None:
        ema.copy_to(export.parameters())
    export.eval()
    meta = dataclasses.replace(meta, base_model=_components_source(base))
    with atomic_dir(run / "final") as tmp:
        if cfg.export_full_pipeline:
            pipe = _pipeline_with(export, base, cfg.guidance_encoding)
            pipe.gsdit_meta = dataclasses.replace(meta)
            pipe.save_pretrained(tmp)
        else:
            export.save_pretrained(tmp / "transformer")
            write_meta(tmp, meta)
    return export


@torch.no_grad()
def _final_eval(
    run: Path, transformer, dataset, scheduler, n_pad: int, rotary_fn, device, n: int = 8
) -> dict:
    """Does the model use the render? Loss on up to ``n`` clips at fixed t and noise, with the cached guidance
    and with the guidance latents zeroed; written to RUN/final_eval.json."""
    from gsdit.dit.guidance import sample_video_latents
    from gsdit.dit.model import add_noise, diffusion_loss, gsdit_forward, pad_front

    tr = transformer.to(device).eval()
    scaling = float(dataset.manifest["scaling_factor"])
    steps = torch.tensor([100, 300, 500, 700, 900])
    a_t = scheduler.alphas_cumprod.to(torch.float32)[steps].to(device)
    pred_type = scheduler.config.prediction_type
    losses = {"guidance": [], "zero_guidance": []}
    for i in range(min(n, len(dataset))):
        item = dataset[i]
        x0 = pad_front(sample_video_latents(item["posterior"][None].float(), scaling, sample=False), n_pad)
        x0 = x0.expand(len(steps), *x0.shape[1:]).to(device)
        g = pad_front(item["guidance"][None].float(), n_pad).expand(len(steps), *x0.shape[1:]).to(device)
        text = item["prompt_embeds"][None].float().expand(len(steps), -1, -1).to(device)
        noise = torch.randn(x0.shape, generator=torch.Generator().manual_seed(i)).to(device)
        z_t = add_noise(x0, noise, a_t)
        rot = rotary_fn(tr.config, x0.shape[1], x0.shape[3], x0.shape[4], device=device)
        for key, guide in (("guidance", g), ("zero_guidance", torch.zeros_like(g))):
            pred = gsdit_forward(tr, z_t, guide, text, steps.to(device), rot)
            losses[key].append(diffusion_loss(pred, x0, noise, z_t, a_t, pred_type).mean().item())
    result = {k: float(np.mean(v)) for k, v in losses.items()}
    result.update(timesteps=steps.tolist(), clips=len(losses["guidance"]))
    (run / "final_eval.json").write_text(json.dumps(result, indent=2) + "\n")
    logger.info("final eval loss: %s", result)
    return result


def _pipeline_with(transformer, base: str, guidance_encoding: str):
    from diffusers import AutoencoderKLCogVideoX
    from transformers import AutoTokenizer, T5EncoderModel

    from gsdit.dit.pipeline import GSDiTPipeline

    src = _components_source(base)
    return GSDiTPipeline(
        vae=AutoencoderKLCogVideoX.from_pretrained(src, subfolder="vae"),
        text_encoder=T5EncoderModel.from_pretrained(src, subfolder="text_encoder"),
        tokenizer=AutoTokenizer.from_pretrained(src, subfolder="tokenizer"),
        transformer=transformer,
        scheduler=_load_scheduler(src),
        guidance_encoding=guidance_encoding,
    )


def _final_sample(cfg: TrainConfig, run: Path, transformer, base: str) -> None:
    """[guidance | generated | original] of the first training clip, when its pixels are at hand."""
    from gsdit.dit.data import crop_resize, list_samples
    from gsdit.io.video import read_video, write_video

    pairs = Path(cfg.data_dir) if cfg.data_dir else run / "data"
    if cfg.guidance_source != "render" or not pairs.is_dir():
        logger.info("no pixel guidance at hand: skipping the final sample")
        return
    sample = list_samples(pairs)[0]
    guide, fps = read_video(sample / "guidance.mp4", max_frames=cfg.num_frames)
    video, _ = read_video(sample / "video.mp4", max_frames=cfg.num_frames)
    guide, video = crop_resize(guide, cfg.height, cfg.width), crop_resize(video, cfg.height, cfg.width)
    pipe = _pipeline_with(transformer, base, cfg.guidance_encoding)
    pipe.set_progress_bar_config(disable=True)
    if torch.cuda.is_available():
        pipe.enable_model_cpu_offload()
    caption = (sample / "caption.txt").read_text().strip()
    out = pipe(
        guide,
        prompt=caption,
        num_inference_steps=cfg.sample_steps,
        generator=torch.Generator().manual_seed(cfg.seed),
    ).frames[0]
    gen = (np.clip(out, 0, 1) * 255).round().astype(np.uint8)
    write_video(run / "sample.mp4", np.concatenate([guide, gen, video], axis=2), fps=fps)


def main(argv: list[str] | None = None) -> int:
    """``python -m gsdit.dit.train --config PRESET|FILE [--set field=value ...]`` (also under accelerate)."""
    from gsdit.dit.config import PRESETS, field_help

    parser = argparse.ArgumentParser(
        prog="python -m gsdit.dit.train",
        description="Train GS-DiT. Fields (--set NAME=VALUE):\n"
        + "\n".join(f"  {k}: {v}" for k, v in field_help().items()),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--config", default="tiny-cpu", help=f"preset {sorted(PRESETS)} or a YAML/JSON file")
    parser.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE", help="override a field")
    parser.add_argument("--resume", default=None, help="run folder or checkpoint folder to continue")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s: %(message)s")
    try:
        overrides = parse_overrides(args.set)
        if args.resume:
            overrides["resume"] = args.resume
        run = train_dit(args.config, overrides)
    except InputError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(json.dumps({"run": str(run)}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
