"""Widening CogVideoX's patch embedding for the guidance latents (GS-DiT §3.3).

GS-DiT conditions CogVideoX on the latents of the rendered guidance video by concatenating them to the noisy
latents on the channel axis, ``[z_t, g]`` (16 + 16 = 32 channels). The patch embedding's projection is
widened to the new channel count and the new weights start at zero, so the widened model computes exactly
what the base model computes, whatever the guidance holds, until training moves the new weights.

The state dict of the widened projection is the plain one diffusers would build for ``in_channels = 32``
(``patch_embed.proj.weight`` of shape [D, 32, p, p] for CogVideoX 1.0, [D, 32·p_t·p·p] for 1.5), and the
model's config records the new ``in_channels``, so a widened model saved with ``save_pretrained`` loads
back with diffusers' own ``CogVideoXTransformer3DModel.from_pretrained``.

Inside this package the projection is an instance of :class:`GuidancePatchConv2d` or
:class:`GuidancePatchLinear`. They hold the same parameters as ``nn.Conv2d`` / ``nn.Linear`` but evaluate the
two channel groups separately, ``W·[x, g] = W_x·x + W_g·g``: the base term is computed with the very tensors
the base model uses, and ``W_g = 0`` adds an exact zero. A single fused convolution over 32 channels would
only agree to rounding (the reduction order changes with the channel count), which is why the split exists.
A model loaded by plain diffusers gets the fused projection and agrees with this one to rounding.
"""

from __future__ import annotations

import logging

import torch
import torch.nn.functional as F
from torch import nn

__all__ = [
    "GuidancePatchConv2d",
    "GuidancePatchLinear",
    "widen_patch_embed",
    "install_guidance_projection",
    "guidance_channels",
]

logger = logging.getLogger(__name__)


class GuidancePatchConv2d(nn.Conv2d):
    """Patch projection of CogVideoX 1.0 over ``[x, g]`` channels, as ``conv(x, W_x) + conv(g, W_g)``.

    Parameters (``weight`` [D, C_x + C_g, p, p], ``bias`` [D]) are those of the plain ``nn.Conv2d``.
    """

    def __init__(self, *args, base_in_channels: int, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        assert 0 < base_in_channels < self.in_channels, (base_in_channels, self.in_channels)
        self.base_in_channels = base_in_channels

    def forward(self, inp: torch.Tensor) -> torch.Tensor:  # [N, C_x + C_g, H, W] -> [N, D, H/p, W/p]
        c_x = self.base_in_channels
        w_x = self.weight[:, :c_x].contiguous()
        w_g = self.weight[:, c_x:].contiguous()
        y_x = F.conv2d(inp[:, :c_x].contiguous(), w_x, self.bias, self.stride, self.padding)
        y_g = F.conv2d(inp[:, c_x:].contiguous(), w_g, None, self.stride, self.padding)
        return y_x + y_g

    def extra_repr(self) -> str:
        return super().extra_repr() + f", base_in_channels={self.base_in_channels}"


class GuidancePatchLinear(nn.Linear):
    """Patch projection of CogVideoX 1.5 over ``[x, g]`` features, evaluated as ``W_x·x + b + W_g·g``.

    CogVideoX 1.5 flattens a patch as (C, p_t, p, p) with the channel outermost, so the first
    ``C_x·p_t·p·p`` input features are the base channels and the rest are the guidance channels.
    """

    def __init__(self, *args, base_in_features: int, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        assert 0 < base_in_features < self.in_features, (base_in_features, self.in_features)
        self.base_in_features = base_in_features

    def forward(self, inp: torch.Tensor) -> torch.Tensor:  # [..., K_x + K_g] -> [..., D]
        k_x = self.base_in_features
        w_x = self.weight[:, :k_x].contiguous()
        w_g = self.weight[:, k_x:].contiguous()
        return F.linear(inp[..., :k_x].contiguous(), w_x, self.bias) + F.linear(
            inp[..., k_x:].contiguous(), w_g
        )

    def extra_repr(self) -> str:
        return super().extra_repr() + f", base_in_features={self.base_in_features}"


def _patch_volume(transformer: nn.Module) -> int:
    cfg = transformer.config
    p_t = cfg.patch_size_t or 1
    return p_t * cfg.patch_size * cfg.patch_size


def install_guidance_projection(transformer: nn.Module, base_in_channels: int) -> nn.Module:
    """Swap a widened transformer's plain patch projection for the split one, sharing its parameters.

    Used after loading a GS-DiT transformer (``in_channels = base + guidance``) with diffusers. Idempotent.
    """
    proj = transformer.patch_embed.proj
    if isinstance(proj, GuidancePatchConv2d | GuidancePatchLinear):
        return transformer
    in_channels = transformer.config.in_channels
    if not 0 < base_in_channels < in_channels:
        raise ValueError(f"base_in_channels={base_in_channels} must lie in (0, in_channels={in_channels})")
    if isinstance(proj, nn.Conv2d):
        assert proj.in_channels == in_channels, (proj.in_channels, in_channels)
        new = GuidancePatchConv2d(
            proj.in_channels,
            proj.out_channels,
            kernel_size=proj.kernel_size,
            stride=proj.stride,
            padding=proj.padding,
            bias=proj.bias is not None,
            base_in_channels=base_in_channels,
            device="meta",
        )
    elif isinstance(proj, nn.Linear):
        vol = _patch_volume(transformer)
        assert proj.in_features == in_channels * vol, (proj.in_features, in_channels, vol)
        new = GuidancePatchLinear(
            proj.in_features,
            proj.out_features,
            bias=proj.bias is not None,
            base_in_features=base_in_channels * vol,
            device="meta",
        )
    else:  # pragma: no cover - diffusers only builds these two
        raise TypeError(f"unsupported patch projection {type(proj).__name__}")
    new.weight = proj.weight
    new.bias = proj.bias
    transformer.patch_embed.proj = new
    return transformer


def guidance_channels(transformer: nn.Module) -> int:
    """Number of guidance channels a transformer with a split projection takes (0 for a base model)."""
    proj = transformer.patch_embed.proj
    if isinstance(proj, GuidancePatchConv2d):
        return proj.in_channels - proj.base_in_channels
    if isinstance(proj, GuidancePatchLinear):
        return (proj.in_features - proj.base_in_features) // _patch_volume(transformer)
    return 0


@torch.no_grad()
def widen_patch_embed(transformer: nn.Module, extra_channels: int = 16) -> nn.Module:
    """Widen a CogVideoX transformer's patch embedding by ``extra_channels`` zero-initialised input channels.

    The transformer is modified in place and returned: ``patch_embed.proj`` takes ``in_channels +
    extra_channels`` channels (``[z_t, g]`` on the channel axis, base channels first), the new weights are
    zero, and ``transformer.config.in_channels`` is updated so ``save_pretrained`` / diffusers'
    ``from_pretrained`` round-trip. ``out_channels`` is unchanged: the model still predicts the 16 latent
    channels of the video. The output equals the base model's bit for bit for any finite guidance input.
    """
    if extra_channels <= 0:
        raise ValueError(f"extra_channels must be positive, got {extra_channels}")
    if guidance_channels(transformer):
        raise ValueError("transformer is already widened (its patch projection takes guidance channels)")
    cfg = transformer.config
    base_in = cfg.in_channels
    if cfg.out_channels is None:
        # CogVideoX uses in_channels as out_channels when out_channels is unset; pin it before widening.
        transformer.register_to_config(out_channels=base_in)
    proj = transformer.patch_embed.proj
    new_in = base_in + extra_channels
    if isinstance(proj, nn.Conv2d):
        weight = torch.zeros(
            proj.out_channels, new_in, *proj.kernel_size, dtype=proj.weight.dtype, device=proj.weight.device
        )
        weight[:, :base_in] = proj.weight
        new = GuidancePatchConv2d(
            new_in,
            proj.out_channels,
            kernel_size=proj.kernel_size,
            stride=proj.stride,
            padding=proj.padding,
            bias=proj.bias is not None,
            base_in_channels=base_in,
            device="meta",
        )
    elif isinstance(proj, nn.Linear):
        vol = _patch_volume(transformer)
        assert proj.in_features == base_in * vol, (proj.in_features, base_in, vol)
        weight = torch.zeros(
            proj.out_features, new_in * vol, dtype=proj.weight.dtype, device=proj.weight.device
        )
        weight[:, : base_in * vol] = proj.weight
        new = GuidancePatchLinear(
            new_in * vol,
            proj.out_features,
            bias=proj.bias is not None,
            base_in_features=base_in * vol,
            device="meta",
        )
    else:  # pragma: no cover
        raise TypeError(f"unsupported patch projection {type(proj).__name__}")
    new.weight = nn.Parameter(weight, requires_grad=proj.weight.requires_grad)
    new.bias = proj.bias
    transformer.patch_embed.proj = new
    transformer.register_to_config(in_channels=new_in)
    logger.info("widened patch embedding %d -> %d input channels (new weights zero)", base_in, new_in)
    return transformer
