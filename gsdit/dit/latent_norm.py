"""Per-channel normalisation of the latents the transformer sees (ours; CogVideoX has one scalar).

CogVideoX trains on ``scaling_factor · z``, one number chosen so the scaled latents have unit variance over
all elements. One number serves only latents whose channels share a mean. The small VAE trained here
(``weights/gsdit-vae-cpu-small``) has no such latents: its channels' means lie between −2.3 and +2.2 while
each channel varies by only 0.23–0.6 around its mean, so 86 % of the "unit variance" is constant per-channel
offsets. A transformer trained on such latents meets a loss that rewards getting the offsets right, and the
noise of the diffusion schedule drowns the content (the part that varies) several times earlier than the
schedule assumes.

:class:`ChannelNorm` fixes both with one affine map per channel, applied on top of the scalar scaling:

    z_model = (scaling · z − mean_c) / std_c          z = (std_c · z_model + mean_c) / scaling

with ``mean_c`` / ``std_c`` measured on the scaled posterior means of training clips
(:func:`measure_channel_norm`). It is recorded in the GS-DiT checkpoint's ``gsdit.json``
(``latent_mean`` / ``latent_std``), so the pipeline encodes the guidance and decodes the output with the
numbers the transformer was trained with; a checkpoint without them uses the scalar scaling alone, as
CogVideoX does. Training turns it on with ``latent_norm: channel`` (:class:`~gsdit.dit.config.TrainConfig`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import torch

from gsdit.errors import InputError

__all__ = ["ChannelNorm", "measure_channel_norm", "cache_channel_norm", "channel_norm_of"]


@dataclass(frozen=True)
class ChannelNorm:
    """``mean`` and ``std`` per latent channel, in scaled-latent units (module docstring)."""

    mean: tuple[float, ...]
    std: tuple[float, ...]

    def __post_init__(self) -> None:
        check_channel_norm(self.mean, self.std, "ChannelNorm")

    def _view(self, values: tuple[float, ...], z: torch.Tensor, dim: int) -> torch.Tensor:
        if z.shape[dim] != len(values):
            raise ValueError(f"latents have {z.shape[dim]} channels on dim {dim}, the norm {len(values)}")
        shape = [1] * z.ndim
        shape[dim] = len(values)
        return torch.tensor(values, dtype=z.dtype, device=z.device).view(shape)

    def apply(self, z: torch.Tensor, dim: int = 2) -> torch.Tensor:
        """Scaled latents → the transformer's latents (channels on ``dim``; [B, T, C, h, w] by default)."""
        return (z - self._view(self.mean, z, dim)) / self._view(self.std, z, dim)

    def invert(self, z: torch.Tensor, dim: int = 2) -> torch.Tensor:
        """The transformer's latents → scaled latents."""
        return z * self._view(self.std, z, dim) + self._view(self.mean, z, dim)


def check_channel_norm(mean, std, what: str) -> None:
    """An :class:`InputError` unless ``mean`` and ``std`` are equally long lists of finite numbers and every
    std is > 0."""
    ok = (
        isinstance(mean, Sequence)
        and isinstance(std, Sequence)
        and len(mean) == len(std) > 0
        and all(isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v) for v in mean)
        and all(
            isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v) and v > 0 for v in std
        )
    )
    if not ok:
        raise InputError(
            f"{what}: latent_mean / latent_std must be equally long lists of finite numbers, std > 0"
        )


def channel_norm_of(meta) -> ChannelNorm | None:
    """The :class:`ChannelNorm` a :class:`~gsdit.dit.checkpoint.GSDiTMeta` records, or None (scalar only)."""
    if getattr(meta, "latent_mean", None) is None and getattr(meta, "latent_std", None) is None:
        return None
    return ChannelNorm(tuple(float(v) for v in meta.latent_mean), tuple(float(v) for v in meta.latent_std))


def measure_channel_norm(latents: Sequence[torch.Tensor], dim: int = 1) -> ChannelNorm:
    """Mean and std per channel over all elements of ``latents`` (scaled; channels on ``dim`` of each)."""
    flat = torch.cat([z.movedim(dim, 0).reshape(z.shape[dim], -1).double() for z in latents], dim=1)
    mean = flat.mean(1)
    std = flat.std(1).clamp_min(1e-6)
    return ChannelNorm(tuple(round(float(v), 6) for v in mean), tuple(round(float(v), 6) for v in std))


def cache_channel_norm(dataset, n: int = 32) -> ChannelNorm:
    """:func:`measure_channel_norm` of the first ``n`` clips of a latent cache: their posterior means
    (the first half of the cached posterior's channels) times the cache's scaling factor."""
    scaling = float(dataset.manifest["scaling_factor"])
    lat = []
    for i in range(min(n, len(dataset))):
        post = dataset[i]["posterior"].float()  # [T, 2C, h, w]
        lat.append(post[:, : post.shape[1] // 2] * scaling)
    return measure_channel_norm(lat, dim=1)
