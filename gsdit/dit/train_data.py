"""The data of a GS-DiT training run, checked before anything is written and cached once.

:func:`check_inputs` finds every input of a config (data folder and its samples, a latent cache and whether it
matches, the base model path, bitsandbytes) before the run folder is made; :func:`prepare_data` writes the
synthetic toy set when no data is given and the latent/T5 cache (:func:`gsdit.dit.data.prepare_dataset`) on
the main process.
"""

from __future__ import annotations

import logging
from pathlib import Path

import torch

from gsdit.dit.checks import looks_like_path
from gsdit.dit.config import TrainConfig
from gsdit.dit.data import list_samples, prepare_dataset, read_manifest, write_synthetic_pairs
from gsdit.dit.small_base import check_vae_path
from gsdit.dit.train_export import components_source
from gsdit.errors import InputError

__all__ = ["check_inputs", "prepare_data", "check_cache"]

logger = logging.getLogger(__name__)


def check_inputs(cfg: TrainConfig) -> None:
    """Bad input fails before anything is written."""
    if cfg.use_8bit_adam:
        try:
            import bitsandbytes  # noqa: F401
        except ImportError:
            raise InputError("use_8bit_adam=True needs bitsandbytes (pip install bitsandbytes)") from None
    if cfg.base_model is None and cfg.vae_path is not None and cfg.resume is None:
        check_vae_path(cfg.vae_path)
        if cfg.latent_scaling is None and cfg.data_dir is None:
            raise InputError("latent_scaling None is measured on data_dir: set data_dir or latent_scaling")
    if cfg.base_model is not None and (cfg.vae_path is not None or cfg.latent_scaling is not None):
        raise InputError("vae_path / latent_scaling apply to the tiny base only (base_model None)")
    if cfg.data_dir is not None and not Path(cfg.data_dir).is_dir():
        raise InputError(f"data_dir {cfg.data_dir} is not a directory")
    has_cache = cfg.cache_dir is not None and (Path(cfg.cache_dir) / "manifest.json").is_file()
    if cfg.cache_dir is not None and cfg.data_dir is None and not has_cache:
        raise InputError(f"cache_dir {cfg.cache_dir} holds no manifest.json and no data_dir is given")
    if cfg.base_model is not None and cfg.data_dir is None and not has_cache and cfg.resume is None:
        raise InputError("no data: set data_dir (samples) or cache_dir (a prepare_dataset cache)")
    if cfg.base_model and looks_like_path(cfg.base_model) and not Path(cfg.base_model).expanduser().exists():
        raise InputError(
            f"base_model {cfg.base_model} does not exist (a local folder, or a hub id owner/name)"
        )
    if has_cache:
        check_cache(cfg, read_manifest(cfg.cache_dir))
    if cfg.data_dir is not None:
        list_samples(cfg.data_dir, need_guidance=cfg.guidance_source == "render")
    elif cfg.base_model is None and not has_cache and cfg.synthetic_samples < cfg.train_batch_size:
        raise InputError(
            f"synthetic_samples={cfg.synthetic_samples} cannot fill a batch of train_batch_size="
            f"{cfg.train_batch_size}"
        )


def prepare_data(cfg: TrainConfig, run: Path, base: str, accelerator) -> Path:
    """The latent cache of the run, made on the main process if missing."""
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
                components_source(base),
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


def check_cache(cfg: TrainConfig, manifest: dict) -> None:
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
