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
    RUN/base/                             tiny random base or vae_path's VAE + tiny parts (base_model None)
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

The run folder and its checkpoints are :mod:`gsdit.dit.train_state`; the data checks and the latent cache
:mod:`gsdit.dit.train_data`; final/, the eval and the sample :mod:`gsdit.dit.train_export`. Every config
field is checked (:func:`gsdit.dit.config.validate`) and the data found before anything is written.

Resuming (``resume=RUN`` or a checkpoint folder) restores everything a step depends on: weights, optimiser
and LR-scheduler state, EMA, RNG states and the data position. Noise, timesteps, posterior draws and caption
dropout come from a generator seeded by (seed, process, micro-step) and the data order is a function of
(seed, epoch), so the resumed run's next losses equal those of an uninterrupted run. A run folder resumes
from its newest intact checkpoint (a truncated newer one is skipped with a warning).
"""

from __future__ import annotations

import argparse
import csv
import json
import logging
import math
import sys
import time
from pathlib import Path

import torch

from gsdit.dit.checkpoint import load_gsdit_transformer, read_meta
from gsdit.dit.config import PRESETS, TrainConfig, dump_config, field_help, load_config
from gsdit.dit.data import CachedGuidanceDataset, EpochSampler
from gsdit.dit.guidance import sample_video_latents
from gsdit.dit.latent_norm import cache_channel_norm, channel_norm_of
from gsdit.dit.model import (
    add_noise,
    diffusion_loss,
    gsdit_forward,
    pad_front,
    rotary_embeddings,
    temporal_padding,
)
from gsdit.dit.small_base import save_run_base
from gsdit.dit.train_data import check_cache, check_inputs, prepare_data
from gsdit.dit.train_export import components_source, export_final, final_eval, final_sample, load_scheduler
from gsdit.dit.train_state import (
    TrainState,
    check_resume_config,
    load_run_state,
    resolve_run,
    save_checkpoint,
)
from gsdit.errors import InputError
from gsdit.io.atomic import atomic_path
from gsdit.utils.curves import plot_curves
from gsdit.utils.overrides import parse_overrides

__all__ = ["train_dit", "plot_loss_curve", "main"]

logger = logging.getLogger(__name__)

_CSV_FIELDS = ["step", "loss", "lr", "grad_norm", "elapsed_s", "samples_per_s"]


def _step_generator(seed: int, process: int, micro_step: int) -> torch.Generator:
    """The generator of one micro-step: a pure function of (seed, process, micro_step)."""
    return torch.Generator().manual_seed((seed * 1_000_003 + process * 7_919 + micro_step) % (2**63))


def _read_csv(path: Path) -> list[dict]:
    if not path.is_file():
        return []
    with path.open() as f:
        return list(csv.DictReader(f))


def _write_csv(path: Path, rows: list[dict]) -> None:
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


def train_dit(config: str | Path | TrainConfig = "tiny-cpu", overrides: dict | None = None) -> Path:
    """Train GS-DiT; returns the run folder (module docstring). ``config``: preset, file or TrainConfig."""
    from accelerate import Accelerator
    from accelerate.utils import DistributedType, ProjectConfiguration, broadcast_object_list, set_seed
    from diffusers.optimization import get_scheduler
    from diffusers.training_utils import EMAModel

    cfg = load_config(config, overrides)
    check_inputs(cfg)

    # 1. Accelerator and run folder
    accelerator = Accelerator(
        gradient_accumulation_steps=cfg.gradient_accumulation_steps,
        mixed_precision=cfg.mixed_precision,
        project_config=ProjectConfiguration(project_dir=cfg.output_dir),
    )
    run, resume_from = resolve_run(cfg)
    run = Path(broadcast_object_list([str(run)])[0]) if accelerator.num_processes > 1 else run
    if resume_from is not None:
        check_resume_config(cfg, run)
    if accelerator.distributed_type == DistributedType.FSDP and cfg.ema:
        raise InputError("ema=True is not supported with FSDP (parameters are sharded); use DDP or ZeRO-2")
    if accelerator.is_main_process:
        (run / "logs").mkdir(parents=True, exist_ok=True)
        if resume_from is None:
            (run / "config.yaml").write_text(dump_config(cfg))
    set_seed(cfg.seed)

    # 2. Base model: a given one, or tiny random components made by this run
    if cfg.base_model is None:
        base = str(run / "base")
        if accelerator.is_main_process and not (run / "base" / "model_index.json").is_file():
            save_run_base(cfg, run / "base")
        accelerator.wait_for_everyone()
    else:
        base = cfg.base_model

    # 3. Data: latents and T5 embeddings, cached once
    cache = prepare_data(cfg, run, base, accelerator)
    dataset = CachedGuidanceDataset(cache)
    check_cache(cfg, dataset.manifest)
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
    transformer, meta = load_gsdit_transformer(base)
    if read_meta(base) is not None and meta.guidance_encoding != cfg.guidance_encoding:
        raise InputError(
            f"checkpoint {base} was trained with guidance_encoding={meta.guidance_encoding!r}, "
            f"config says {cfg.guidance_encoding!r}"
        )
    meta.guidance_encoding = cfg.guidance_encoding
    norm = channel_norm_of(meta)  # a GS-DiT base keeps the latent space it was trained in
    if norm is None and cfg.latent_norm == "channel":
        norm = cache_channel_norm(dataset)
        meta.latent_mean, meta.latent_std = list(norm.mean), list(norm.std)
        logger.info("per-channel latent norm (gsdit.dit.latent_norm) from %d clips", min(32, len(dataset)))
    scheduler = load_scheduler(components_source(base))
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
    state = TrainState()
    if ema is not None:
        ema.to(accelerator.device)

    # 5. Resume
    log_csv = run / "logs" / "train_log.csv"
    rows: list[dict] = []
    if resume_from is not None:
        logger.info("resuming from %s", resume_from)
        try:
            accelerator.load_state(str(resume_from))
        except (
            OSError,
            RuntimeError,
            ValueError,
            KeyError,
            EOFError,
        ) as e:  # a damaged or foreign checkpoint
            why = " ".join(f"{type(e).__name__}: {e}".split())[:300]
            raise InputError(f"resume: cannot load checkpoint {resume_from} ({why})") from None
        load_run_state(resume_from, state, ema, accelerator.device)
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
    lat_t, lat_h, lat_w = dataset[0]["posterior"].shape[0], *dataset[0]["posterior"].shape[-2:]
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
                if norm is not None:
                    x0, g = norm.apply(x0, dim=2), norm.apply(g, dim=2)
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
                save_checkpoint(accelerator, run, state, ema, cfg.checkpoints_total_limit)
            if state.global_step >= cfg.max_train_steps:
                done = True
                break
            if cfg.stop_after_steps is not None and state.global_step - start_step >= cfg.stop_after_steps:
                if state.global_step % cfg.checkpointing_steps:
                    save_checkpoint(accelerator, run, state, ema, cfg.checkpoints_total_limit)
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
        export = export_final(cfg, run, accelerator.unwrap_model(transformer), full_state, ema, meta, base)
        if _read_csv(log_csv):
            plot_loss_curve(log_csv, run / "loss_curve.png", title=f"GS-DiT {run.name}")
        final_eval(run, export, dataset, scheduler, n_pad, rotary_embeddings, device, norm=norm)
        if cfg.final_sample:
            final_sample(cfg, run, export, base, meta)
        if tb is not None:
            tb.close()
        logger.info("run %s done in %.1f s", run, time.time() - t_start)
    accelerator.wait_for_everyone()
    accelerator.end_training()
    return run


def main(argv: list[str] | None = None) -> int:
    """``python -m gsdit.dit.train --config PRESET|FILE [--set field=value ...]`` (also under accelerate)."""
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
