"""The base model a run makes when ``base_model`` is None: tiny random components, or a given VAE with them.

``tiny-cpu`` uses the tiny random VAE of :mod:`gsdit.dit.tiny`. ``small-cpu`` names a trained
``AutoencoderKLCogVideoX`` folder in ``vae_path`` (``weights/gsdit-vae-cpu-small``): the run's base is then
that VAE, the tiny random T5 and tokenizer (text is not the point of these runs; captions may be empty), a
small random transformer sized by the ``tiny_*`` fields, and CogVideoX-2b's scheduler.

The latent scaling: CogVideoX trains on ``scaling_factor · z`` with z the VAE latents, the factor chosen so
the scaled latents have unit variance. :func:`measure_latent_std` encodes the first clips of the training
data (posterior means) and the base VAE's config gets ``scaling_factor = 1/std`` unless ``latent_scaling``
gives it; :func:`gsdit.dit.guidance.encode_guidance`, the latent cache and :class:`GSDiTPipeline` all read
``vae.config.scaling_factor``, so the value travels with the checkpoint.
"""

from __future__ import annotations

import json
import logging
from pathlib import Path

import torch

from gsdit.dit.config import TrainConfig
from gsdit.errors import InputError

__all__ = ["check_vae_path", "load_vae", "vae_spatial_factor", "measure_latent_std", "save_run_base"]

logger = logging.getLogger(__name__)


def check_vae_path(path: str) -> None:
    """A one-line InputError unless ``path`` is a diffusers AutoencoderKLCogVideoX folder."""
    p = Path(path).expanduser()
    if not (p / "config.json").is_file():
        raise InputError(
            f"vae_path {path} is no VAE folder (no config.json): train or fetch the small VAE first, "
            "or pass --set vae_path=DIR"
        )
    try:
        cls = json.loads((p / "config.json").read_text()).get("_class_name")
    except (ValueError, OSError) as e:
        raise InputError(f"vae_path {path}: config.json unreadable ({' '.join(str(e).split())})") from None
    if cls != "AutoencoderKLCogVideoX":
        raise InputError(f"vae_path {path}: config.json is a {cls!r}, need AutoencoderKLCogVideoX")


def load_vae(path: str):
    """The AutoencoderKLCogVideoX of ``path`` (checked first), in eval mode, fp32."""
    from diffusers import AutoencoderKLCogVideoX

    check_vae_path(path)
    return AutoencoderKLCogVideoX.from_pretrained(str(Path(path).expanduser())).eval()


def vae_spatial_factor(vae) -> int:
    """Pixels per latent cell along height and width: 2^(blocks − 1) (8 for CogVideoX's VAE)."""
    return 2 ** (len(vae.config.block_out_channels) - 1)


@torch.no_grad()
def measure_latent_std(vae, pairs_dir: str | Path, height: int, width: int, num_frames: int, n: int = 32):
    """(std, mean) over all elements of the posterior means of the first ``n`` clips (``video.mp4``)."""
    from gsdit.dit.data import _read_frames, crop_resize, list_samples
    from gsdit.dit.guidance import encode_video_posterior, frames_to_tensor

    vals = []
    for s in list_samples(pairs_dir, need_guidance=False)[:n]:
        video = crop_resize(_read_frames(s / "video.mp4", num_frames), height, width)
        post = encode_video_posterior(vae, frames_to_tensor(video)[None])[0]  # [T, 2C, h, w]
        vals.append(post[:, : post.shape[1] // 2].flatten().float())
    z = torch.cat(vals)
    return float(z.std()), float(z.mean())


def save_run_base(cfg: TrainConfig, out_dir: Path) -> Path:
    """Write the run's base (module docstring) as a diffusers CogVideoXPipeline folder at ``out_dir``."""
    from gsdit.dit.tiny import TinySpec, save_tiny_base

    vae = None
    factor = 8
    latent_channels = TinySpec.latent_channels
    if cfg.vae_path is not None:
        vae = load_vae(cfg.vae_path)
        factor = vae_spatial_factor(vae)
        latent_channels = int(vae.config.latent_channels)
        mult = cfg.tiny_patch_size * factor
        if cfg.height % mult or cfg.width % mult:
            raise InputError(
                f"height/width must be multiples of {mult} (VAE x{factor} · patch {cfg.tiny_patch_size}) "
                f"for the VAE of {cfg.vae_path}"
            )
        scaling = cfg.latent_scaling
        if scaling is None:
            if cfg.data_dir is None:
                raise InputError(
                    "latent_scaling None is measured on data_dir: set data_dir or latent_scaling"
                )
            std, mean = measure_latent_std(vae, cfg.data_dir, cfg.height, cfg.width, cfg.num_frames)
            scaling = 1.0 / std
            logger.info("latent std %.4f (mean %.4f) -> scaling_factor %.4f", std, mean, scaling)
        vae.register_to_config(scaling_factor=float(scaling))
    elif cfg.latent_scaling is not None:
        raise InputError("latent_scaling needs vae_path (the tiny random VAE keeps its own)")
    spec = TinySpec(
        latent_channels=latent_channels,
        num_layers=cfg.tiny_num_layers,
        num_heads=cfg.tiny_num_heads,
        head_dim=cfg.tiny_head_dim,
        time_embed_dim=cfg.tiny_time_embed_dim,
        patch_size=cfg.tiny_patch_size,
        patch_size_t=cfg.tiny_patch_size_t,
        sample_height=cfg.height // factor,
        sample_width=cfg.width // factor,
        sample_frames=cfg.num_frames,
    )
    return save_tiny_base(out_dir, spec, seed=cfg.seed, vae=vae)
