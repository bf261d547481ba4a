"""The small CogVideoX VAE trained on this CPU: construction, reconstruction, PSNR, held-out evaluation.

The network is diffusers' ``AutoencoderKLCogVideoX`` unchanged, in a small configuration: ``n`` down/up
blocks of ``block_channels`` give ×2^(n−1) spatial and ×``temporal`` temporal compression (the first
log2(temporal) blocks halve time, as in CogVideoX, whose ×4 is the default: F = 4k+1 frames → k+1 latent
frames; ×2 needs 2 blocks or more, ×4 needs 3), ``latent_channels`` latent channels. Encoding
and decoding go through the VAE's own ``encode`` / ``decode``, i.e. the causal, chunked path that
inference uses (8 frames per encoder call, 2 latent frames per decoder call, carried over by the causal
convolutions' caches), in training too — so training reconstructs exactly what the pipeline will see.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from gsdit.dit.vae_data import eval_clip
from gsdit.errors import InputError

__all__ = ["build_vae", "init_from_vae", "reconstruct", "psnr", "evaluate_heldout", "latent_scaling_factor"]


def build_vae(
    block_channels: tuple[int, ...] = (32, 64, 64),
    layers_per_block: int = 1,
    latent_channels: int = 16,
    norm_groups: int = 8,
    sample_size: tuple[int, int] = (64, 96),
    seed: int = 0,
    temporal: int = 4,
):
    """A randomly initialised ``AutoencoderKLCogVideoX``, deterministic in ``seed`` (×``temporal`` time)."""
    from diffusers import AutoencoderKLCogVideoX

    n = len(block_channels)
    if temporal not in (1, 2, 4):
        raise InputError(f"temporal compression must be 1, 2 or 4, got {temporal}")
    need = temporal.bit_length()  # 1 -> 1 block, 2 -> 2, 4 -> 3
    if n < max(2, need):
        raise InputError(
            f"block_channels needs >= {max(2, need)} blocks (x{temporal} temporal compression), "
            f"got {block_channels}"
        )
    if any(c % norm_groups for c in block_channels):
        raise InputError(f"block_channels {block_channels} must be multiples of norm_groups={norm_groups}")
    torch.manual_seed(seed)
    return AutoencoderKLCogVideoX(
        in_channels=3,
        out_channels=3,
        down_block_types=("CogVideoXDownBlock3D",) * n,
        up_block_types=("CogVideoXUpBlock3D",) * n,
        block_out_channels=tuple(int(c) for c in block_channels),
        latent_channels=int(latent_channels),
        layers_per_block=int(layers_per_block),
        norm_num_groups=int(norm_groups),
        temporal_compression_ratio=int(temporal),
        sample_height=int(sample_size[0]),
        sample_width=int(sample_size[1]),
    )


def reconstruct(vae, x: torch.Tensor, sample: bool = False, generator: torch.Generator | None = None):
    """(reconstruction ``[B, 3, T, H, W]``, posterior) of ``x`` ``[B, 3, T, H, W]`` in [-1, 1].

    ``sample``: decode a draw μ + σ·ε of the posterior (training), else its mode μ (evaluation).
    """
    posterior = vae.encode(x).latent_dist
    z = posterior.sample(generator=generator) if sample else posterior.mode()
    return vae.decode(z).sample, posterior


def psnr(pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """PSNR in dB per clip (leading axis) of [-1, 1] videos, on [0, 1] after clamping ``pred``."""
    p = (pred.clamp(-1, 1) + 1) / 2
    t = (target + 1) / 2
    mse = ((p - t) ** 2).flatten(1).mean(1).clamp_min(1e-12)
    return -10.0 * torch.log10(mse)


@torch.no_grad()
def evaluate_heldout(vae, seeds, frames: int = 17, height: int = 64, width: int = 96) -> dict:
    """Held-out reconstruction PSNR (posterior mode, full causal VAE) of scenes ``seeds``, clean and holed.

    Returns ``{"clips": [{"seed", "psnr_db", "psnr_holes_db"}...], "mean_psnr_db", "mean_psnr_holes_db",
    "min_psnr_db", ...}``.
    """
    rows = []
    for s in seeds:
        row = {"seed": int(s)}
        for key, holes in (("psnr_db", False), ("psnr_holes_db", True)):
            x = torch.from_numpy(eval_clip(int(s), frames, height, width, holes=holes))[None]
            rec, _ = reconstruct(vae, x.to(vae.device, vae.dtype))
            row[key] = round(float(psnr(rec.float().cpu(), x)[0]), 3)
        rows.append(row)
    clean = np.array([r["psnr_db"] for r in rows])
    holed = np.array([r["psnr_holes_db"] for r in rows])
    return {
        "frames": frames,
        "height": height,
        "width": width,
        "clips": rows,
        "mean_psnr_db": round(float(clean.mean()), 3),
        "min_psnr_db": round(float(clean.min()), 3),
        "mean_psnr_holes_db": round(float(holed.mean()), 3),
        "min_psnr_holes_db": round(float(holed.min()), 3),
    }


@torch.no_grad()
def latent_scaling_factor(vae, clips: torch.Tensor) -> float:
    """1 / std of the posterior means of ``clips`` ``[B, 3, T, H, W]``: unit-variance latents for the DiT."""
    z = torch.cat([vae.encode(c[None].to(vae.device, vae.dtype)).latent_dist.mode() for c in clips])
    return float(1.0 / z.float().std().clamp_min(1e-6))


@torch.no_grad()
def init_from_vae(vae, path: str) -> dict:
    """Start ``vae`` from the trained VAE folder ``path``, widening its latent channels if ``vae`` has more.

    Every tensor whose shape matches is copied. Where ``vae`` has more latent channels L' > L: the encoder's
    last convolution keeps the old mean channels as 0..L−1 and the old log-variances as L'..L'+L−1 (the new
    ones keep their fresh initialisation), and every decoder weight that reads the latent (``conv_in`` and the
    spatial norms' ``conv_y`` / ``conv_b``) gets zero weights on the new channels — so the widened VAE decodes
    exactly as the old one until training uses the new channels. Returns ``{"copied", "widened"}`` counts.
    """
    from diffusers import AutoencoderKLCogVideoX

    src_dir = Path(path).expanduser()
    if not (src_dir / "config.json").is_file():
        raise InputError(f"init_from {path}: not a diffusers VAE folder (no config.json)")
    try:
        src = AutoencoderKLCogVideoX.from_pretrained(str(src_dir))
    except (OSError, ValueError, RuntimeError) as e:
        raise InputError(f"init_from {path}: cannot load it as AutoencoderKLCogVideoX ({e})") from None
    old_l, new_l = int(src.config.latent_channels), int(vae.config.latent_channels)
    for key in ("block_out_channels", "layers_per_block", "norm_num_groups", "temporal_compression_ratio"):
        if list(np.atleast_1d(src.config[key])) != list(np.atleast_1d(vae.config[key])):
            raise InputError(f"init_from {path}: its {key} {src.config[key]} differs from {vae.config[key]}")
    if old_l > new_l:
        raise InputError(f"init_from {path}: it has {old_l} latent channels, more than the new {new_l}")
    old, new = src.state_dict(), vae.state_dict()
    copied = widened = 0
    for key, t in new.items():
        o = old.get(key)
        if o is None:
            raise InputError(f"init_from {path}: it has no tensor {key}")
        if o.shape == t.shape:
            t.copy_(o)
            copied += 1
        elif key.startswith("encoder.conv_out") and o.shape[0] == 2 * old_l and t.shape[0] == 2 * new_l:
            t[:old_l] = o[:old_l]  # posterior means
            t[new_l : new_l + old_l] = o[old_l:]  # log-variances
            widened += 1
        elif key.startswith("decoder") and o.ndim > 1 and o.shape[1] == old_l and t.shape[1] == new_l:
            t.zero_()
            t[:, :old_l] = o
            widened += 1
        else:
            raise InputError(
                f"init_from {path}: tensor {key} has shape {tuple(o.shape)}, not {tuple(t.shape)}"
            )
    return {"copied": copied, "widened": widened}
