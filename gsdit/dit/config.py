"""Training configuration of GS-DiT: one dataclass with documented fields, presets by name, overrides.

``load_config("paper")`` / ``load_config("tiny-cpu")`` / ``load_config("small-cpu")`` return a preset;
``load_config("run.yaml")`` reads a
YAML or JSON file whose optional ``preset:`` key names the preset its other keys override;
``overrides={"learning_rate": "1e-4"}`` (values may be strings, as from a command line) is applied last.
The comment after each field is its one-line help (``field_help()`` returns them for a CLI).

Global batch = ``train_batch_size`` × processes × ``gradient_accumulation_steps``; the paper's 8 is 1 × 8 × 1.
"""

from __future__ import annotations

import dataclasses
import inspect
import io
import json
import math
import tokenize
import types
import typing
from dataclasses import dataclass
from pathlib import Path

import yaml

from gsdit.dit.checks import check_frames, check_size
from gsdit.errors import InputError
from gsdit.utils.names import safe_name

__all__ = [
    "TrainConfig",
    "PRESETS",
    "RESUMABLE_CHANGES",
    "preset",
    "load_config",
    "apply_overrides",
    "validate",
    "CHOICES",
    "LR_SCHEDULERS",
    "field_help",
    "dump_config",
]


@dataclass
class TrainConfig:
    """GS-DiT training run (defaults are the paper's setting; see ``PRESETS``)."""

    # --- model
    base_model: str | None = "THUDM/CogVideoX-2b"  # CogVideoX base / GS-DiT checkpoint; None: tiny random
    tiny_num_layers: int = 2  # transformer blocks of the tiny random model (only when base_model is None)
    tiny_num_heads: int = 4  # attention heads of the tiny random transformer (only when base_model is None)
    tiny_head_dim: int = 8  # channels per head of the tiny random transformer (only when base_model is None)
    tiny_time_embed_dim: int = 16  # timestep embedding width of the tiny transformer (base_model None)
    tiny_patch_size: int = 2  # spatial patch of the tiny transformer (base_model None; CogVideoX uses 2)
    tiny_patch_size_t: int | None = None  # temporal patch of the tiny transformer (None; CogVideoX 1.5: 2)
    vae_path: str | None = (
        None  # AutoencoderKLCogVideoX folder for the tiny base (base_model None); None: random
    )
    latent_scaling: float | None = (
        None  # VAE scaling_factor set in the tiny base; None: 1/std of data (vae_path)
    )
    latent_norm: str = "scalar"  # "scalar" (CogVideoX's scaling_factor) or "channel" (+ mean/std per channel)
    # --- data
    data_dir: str | None = (
        None  # samples NAME/{video.mp4,guidance.mp4,caption.txt}; None: toy set (tiny only)
    )
    cache_dir: str | None = None  # latent/T5 cache from prepare_dataset (made if missing); None: RUN/cache
    synthetic_samples: int = 8  # clips in the synthetic toy set (only when data_dir is None)
    height: int = 320  # training height in pixels (multiple of 16)
    width: int = 512  # training width in pixels (multiple of 16)
    num_frames: int = 49  # frames per clip (8k+1; 49 -> 13 latent frames)
    guidance_source: str = "render"  # "render" (guidance.mp4), "inpaint-a" or "inpaint-b" (baselines)
    guidance_encoding: str = "single"  # VAE encoding of each guidance frame: "single" or "pad3-black"
    mask_ratio: float = 0.4  # fraction of mask cells blacked out per guidance frame (inpaint-a / -b)
    mask_cell: int = 16  # square cell size in pixels of the inpaint-a dispersed mask
    grid_cell: int = 256  # square cell size in pixels of the inpaint-b grid mask
    caption_dropout: float = 0.0  # probability of training a sample with the empty prompt (enables CFG)
    sample_posterior: bool = True  # draw x0 from the VAE posterior each step (False: its mean)
    dataloader_num_workers: int = 0  # DataLoader worker processes
    # --- optimisation
    train_batch_size: int = 1  # clips per process per micro-step
    gradient_accumulation_steps: int = 1  # micro-steps per optimiser step
    max_train_steps: int = 100_000  # optimiser steps
    learning_rate: float = 3e-5  # peak learning rate
    lr_scheduler: str = "constant_with_warmup"  # diffusers.optimization.get_scheduler name
    lr_warmup_steps: int = 1000  # linear warm-up steps
    adam_beta1: float = 0.9  # AdamW beta1
    adam_beta2: float = 0.95  # AdamW beta2 (CogVideoX fine-tuning default)
    adam_weight_decay: float = 1e-4  # AdamW weight decay
    adam_epsilon: float = 1e-8  # AdamW epsilon
    max_grad_norm: float = 1.0  # gradient clipping norm (0: off)
    use_8bit_adam: bool = False  # bitsandbytes AdamW8bit instead of torch AdamW
    mixed_precision: str = "bf16"  # accelerate mixed precision: "no", "bf16" or "fp16"
    gradient_checkpointing: bool = True  # recompute transformer blocks in the backward pass
    ema: bool = False  # keep an exponential moving average of the weights (exported if on)
    ema_decay: float = 0.9999  # EMA decay
    seed: int = 42  # seed of weights (tiny), data order, noise and timesteps
    # --- bookkeeping
    output_dir: str = "outputs/dit"  # parent folder of run folders
    run_name: str | None = None  # run folder name; None: "<preset>-<timestamp>"
    resume: str | None = None  # continue a run: its folder or one of its checkpoint folders
    stop_after_steps: int | None = None  # do at most N optimiser steps in this invocation (then resume)
    checkpointing_steps: int = 1000  # save a resumable checkpoint every N optimiser steps
    checkpoints_total_limit: int | None = 3  # keep at most this many checkpoints (None: all)
    log_every: int = 10  # write a CSV / TensorBoard row every N optimiser steps
    tensorboard: bool = True  # also log to TensorBoard when the tensorboard package is installed
    export_full_pipeline: bool = True  # final/ holds the whole pipeline (False: transformer + gsdit.json)
    final_sample: bool = True  # generate one video from the first sample's guidance at the end
    sample_steps: int = 50  # denoising steps of that final sample
    preset_name: str = "paper"  # name of the preset the config started from (informational)


PRESETS: dict[str, dict] = {
    # GS-DiT §4 / appendix: 320×512, 49 frames, batch 8 (1 per GPU on 8 GPUs), lr 3e-5, 100k steps.
    "paper": dict(preset_name="paper"),
    # Tiny random components and a synthetic toy set: runs on a laptop CPU in a few minutes.
    "tiny-cpu": dict(
        preset_name="tiny-cpu",
        base_model=None,
        height=64,
        width=64,
        num_frames=17,
        synthetic_samples=16,
        sample_posterior=False,  # a random VAE's posterior has unit variance: its draws would be pure noise
        train_batch_size=4,
        max_train_steps=1500,
        learning_rate=2e-3,
        lr_scheduler="cosine",
        lr_warmup_steps=20,
        adam_beta2=0.99,
        adam_weight_decay=0.0,
        mixed_precision="no",
        gradient_checkpointing=False,
        ema=True,
        ema_decay=0.99,
        caption_dropout=0.1,
        checkpointing_steps=500,
        checkpoints_total_limit=2,
        log_every=1,
        sample_steps=10,
        seed=0,
    ),
    # A small GS-DiT trained on a 2-core CPU: the trained small VAE (×4 spatial, ×4 temporal, 16 latent
    # channels), the tiny random T5 (text is not the point), a 4-block transformer; 64×96, 17 frames.
    # Data: synthetic own-camera + novel-view pairs (benchmarks/dit_small_data.py), given as data_dir.
    "small-cpu": dict(
        preset_name="small-cpu",
        base_model=None,
        tiny_num_layers=4,
        tiny_num_heads=4,
        tiny_head_dim=32,
        tiny_time_embed_dim=128,
        vae_path="weights/gsdit-vae-cpu-small",
        latent_norm="channel",  # the small VAE's channel means are far from 0 (gsdit.dit.latent_norm)
        height=64,
        width=96,
        num_frames=17,
        sample_posterior=True,  # the trained VAE's posterior std is ~3% of the latents' std
        train_batch_size=8,
        max_train_steps=2000,
        learning_rate=1e-3,
        lr_scheduler="cosine",
        lr_warmup_steps=100,
        adam_beta2=0.99,
        adam_weight_decay=0.0,
        mixed_precision="no",
        gradient_checkpointing=False,
        ema=True,
        ema_decay=0.995,
        caption_dropout=0.1,
        checkpointing_steps=200,
        checkpoints_total_limit=2,
        log_every=5,
        sample_steps=20,
        seed=0,
    ),
}


def preset(name: str) -> TrainConfig:
    """The named preset (``PRESETS``)."""
    if not isinstance(name, str) or name not in PRESETS:
        raise InputError(f"unknown preset {name!r}; choose one of {sorted(PRESETS)}")
    return TrainConfig(**PRESETS[name])


def _field_types() -> dict[str, object]:
    return typing.get_type_hints(TrainConfig)


def _coerce(name: str, value, tp):
    """Convert ``value`` (possibly a command-line string) to the field type ``tp``."""
    raw = value
    args = typing.get_args(tp)
    is_optional = (typing.get_origin(tp) in (typing.Union, types.UnionType)) and type(None) in args
    base = next((a for a in args if a is not type(None)), tp) if is_optional else tp
    if value is None or (is_optional and isinstance(value, str) and value.lower() in ("none", "null")):
        if not is_optional:
            raise InputError(f"config field {name!r} cannot be None")
        return None
    if isinstance(value, bool) and base in (int, float):
        raise InputError(f"config field {name!r}: cannot read {value!r} as {base.__name__}")
    try:
        if base is bool:
            if isinstance(value, str):
                low = value.lower()
                if low not in ("1", "0", "true", "false", "yes", "no", "on", "off"):
                    raise ValueError(value)
                return low in ("1", "true", "yes", "on")
            if not isinstance(value, bool | int):
                raise ValueError(value)
            return bool(value)
        if base is int:
            if isinstance(value, str) and "e" in value.lower():
                value = float(value)  # 1e5
            if isinstance(value, float) and not value.is_integer():
                raise ValueError(value)
            return int(value)
        if base is float:
            return float(value)
        if base is str:
            if not isinstance(value, str):
                raise ValueError(value)
            return value
    except (TypeError, ValueError, OverflowError):
        raise InputError(f"config field {name!r}: cannot read {raw!r} as {base.__name__}") from None
    raise AssertionError(f"unhandled field type {tp}")  # pragma: no cover


def apply_overrides(cfg: TrainConfig, overrides: dict | None) -> TrainConfig:
    """A copy of ``cfg`` with ``overrides`` (field → value) applied; unknown fields raise InputError."""
    if not overrides:
        return dataclasses.replace(cfg)
    types_ = _field_types()
    unknown = sorted(set(overrides) - set(types_))
    if unknown:
        raise InputError(f"unknown config field(s) {unknown}; see TrainConfig")
    return dataclasses.replace(cfg, **{k: _coerce(k, v, types_[k]) for k, v in overrides.items()})


def load_config(config: str | Path | TrainConfig = "paper", overrides: dict | None = None) -> TrainConfig:
    """A preset name, a YAML/JSON file (optional ``preset:`` key) or a TrainConfig, then ``overrides``."""
    if isinstance(config, TrainConfig):
        cfg = config
    elif isinstance(config, str) and config in PRESETS:
        cfg = preset(config)
    else:
        path = Path(config)
        if not path.is_file():
            raise InputError(f"config {str(config)!r} is neither a preset {sorted(PRESETS)} nor a file")
        try:
            text = path.read_text()
            # safe_load: a config file never constructs Python objects (no !!python/object tags)
            data = json.loads(text) if path.suffix == ".json" else yaml.safe_load(text)
        except Exception as e:  # noqa: BLE001 - any read or parse error is bad user input
            raise InputError(f"{path}: cannot parse ({' '.join(str(e).split())})") from None
        if not isinstance(data, dict):
            raise InputError(f"{path}: expected a mapping of config fields")
        name = data.pop("preset", "paper")
        if not isinstance(name, str):
            raise InputError(f"{path}: preset must be a preset name {sorted(PRESETS)}, got {name!r}")
        base = preset(name)
        try:
            cfg = apply_overrides(base, data)
        except InputError as e:
            raise InputError(f"{path}: {e}") from None
    cfg = apply_overrides(cfg, overrides)
    validate(cfg)
    return cfg


LR_SCHEDULERS = (
    "linear",
    "cosine",
    "cosine_with_restarts",
    "polynomial",
    "constant",
    "constant_with_warmup",
)  # the diffusers.optimization.get_scheduler names that need no extra arguments

CHOICES: dict[str, tuple[str, ...]] = {
    "guidance_source": ("render", "inpaint-a", "inpaint-b"),
    "guidance_encoding": ("single", "pad3-black"),
    "latent_norm": ("scalar", "channel"),
    "mixed_precision": ("no", "bf16", "fp16"),
    "lr_scheduler": LR_SCHEDULERS,
}
_POSITIVE_INTS = (
    "tiny_num_layers",
    "tiny_num_heads",
    "tiny_head_dim",
    "tiny_time_embed_dim",
    "tiny_patch_size",
    "synthetic_samples",
    "mask_cell",
    "grid_cell",
    "train_batch_size",
    "gradient_accumulation_steps",
    "max_train_steps",
    "checkpointing_steps",
    "log_every",
    "sample_steps",
)
_OPTIONAL_POSITIVE_INTS = ("stop_after_steps", "checkpoints_total_limit", "tiny_patch_size_t")
_NON_NEGATIVE_INTS = ("dataloader_num_workers", "lr_warmup_steps")
# float field -> (low, high, low inclusive, high inclusive)
_FLOAT_RANGES: dict[str, tuple[float, float, bool, bool]] = {
    "learning_rate": (0.0, math.inf, False, False),
    "adam_beta1": (0.0, 1.0, True, False),
    "adam_beta2": (0.0, 1.0, True, False),
    "adam_weight_decay": (0.0, math.inf, True, False),
    "adam_epsilon": (0.0, math.inf, False, False),
    "max_grad_norm": (0.0, math.inf, True, False),
    "ema_decay": (0.0, 1.0, True, True),
    "mask_ratio": (0.0, 1.0, True, True),
    "caption_dropout": (0.0, 1.0, True, True),
}


def _interval(lo: float, hi: float, lo_in: bool, hi_in: bool) -> str:
    return f"{'[' if lo_in else '('}{lo:g}, {hi:g}{']' if hi_in else ')'}"


def validate(cfg: TrainConfig) -> None:
    """Every field's value, checked in one place before anything is written; InputError names the field."""
    check_size(cfg.height, cfg.width, "height/width")
    check_frames(cfg.num_frames, "num_frames")
    for name, allowed in CHOICES.items():
        if getattr(cfg, name) not in allowed:
            raise InputError(f"{name} must be one of {allowed}, got {getattr(cfg, name)!r}")
    for name in _POSITIVE_INTS:
        if getattr(cfg, name) < 1:
            raise InputError(f"{name} must be >= 1, got {getattr(cfg, name)}")
    for name in _OPTIONAL_POSITIVE_INTS:
        if getattr(cfg, name) is not None and getattr(cfg, name) < 1:
            raise InputError(f"{name} must be >= 1 or None, got {getattr(cfg, name)}")
    for name in _NON_NEGATIVE_INTS:
        if getattr(cfg, name) < 0:
            raise InputError(f"{name} must be >= 0, got {getattr(cfg, name)}")
    if not 0 <= cfg.seed < 2**32:
        raise InputError(f"seed must lie in [0, 2**32), got {cfg.seed}")
    for name, (lo, hi, lo_in, hi_in) in _FLOAT_RANGES.items():
        v = getattr(cfg, name)
        ok = math.isfinite(v) and (lo <= v if lo_in else lo < v) and (v <= hi if hi_in else v < hi)
        if not ok:
            raise InputError(f"{name} must be a finite number in {_interval(lo, hi, lo_in, hi_in)}, got {v}")
    if cfg.latent_scaling is not None and not (math.isfinite(cfg.latent_scaling) and cfg.latent_scaling > 0):
        raise InputError(f"latent_scaling must be a finite number > 0 or None, got {cfg.latent_scaling}")
    for name in ("output_dir", "base_model", "data_dir", "cache_dir", "resume", "vae_path"):
        v = getattr(cfg, name)
        if v is not None and (not v.strip() or "\0" in v):
            raise InputError(f"{name} must be a non-empty path, got {v!r}")
    if cfg.run_name is not None:
        safe_name(cfg.run_name, "run_name")
    safe_name(cfg.preset_name, "preset_name")  # the default run name starts with it


# Fields a resumed run may change; any other difference from the run's config.yaml is refused.
RESUMABLE_CHANGES = frozenset(
    {
        "resume",
        "stop_after_steps",
        "max_train_steps",
        "checkpointing_steps",
        "checkpoints_total_limit",
        "log_every",
        "tensorboard",
        "export_full_pipeline",
        "final_sample",
        "sample_steps",
        "dataloader_num_workers",
        "output_dir",
        "run_name",
        "preset_name",
    }
)


def field_help() -> dict[str, str]:
    """Field name → the one-line comment after it in this file (for CLI help)."""
    src = inspect.getsource(TrainConfig)
    helps: dict[str, str] = {}
    names = {f.name for f in dataclasses.fields(TrainConfig)}
    pending: str | None = None
    for tok in tokenize.generate_tokens(io.StringIO(src).readline):
        if tok.type == tokenize.NAME and tok.string in names and tok.start[1] == 4:
            pending = tok.string
        elif tok.type == tokenize.COMMENT and pending is not None:
            helps[pending] = tok.string.lstrip("# ").strip()
            pending = None
        elif tok.type == tokenize.NEWLINE:
            pending = None
    return helps


def dump_config(cfg: TrainConfig) -> str:
    """YAML text of every field (readable back with ``load_config``)."""
    return yaml.safe_dump(dataclasses.asdict(cfg), sort_keys=False)
