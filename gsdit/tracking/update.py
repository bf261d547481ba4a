"""D3D-PT flow update (RAFT §3.3 with a visibility head) and convex upsampling.

At iteration i, for target frame t: m = MotionEnc(f_{i−1}, Corr(x_{i−1}), v_{i−1});
net = ConvGRU(net, [inp, m]);
Δf = FlowHead(net), Δv = VisHead(net) (a visibility logit), and an upsampling mask for the convex
combination of each full-resolution pixel's 3×3 coarse neighbours (RAFT §3.3, "Upsampling").
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

__all__ = ["MotionEncoder", "ConvGRU", "Head", "convex_upsample"]


class MotionEncoder(nn.Module):
    """Correlation features + current flow (1/8 px) + visibility → motion features (``out`` channels)."""

    def __init__(self, corr_channels: int, out: int = 80, extra: int = 1) -> None:
        super().__init__()
        self.c1 = nn.Conv2d(corr_channels, 96, 1)
        self.c2 = nn.Conv2d(96, 64, 3, padding=1)
        self.f1 = nn.Conv2d(2 + extra, 64, 7, padding=3)
        self.f2 = nn.Conv2d(64, 32, 3, padding=1)
        self.out = nn.Conv2d(96, out - 2 - extra, 3, padding=1)

    def forward(self, flow: torch.Tensor, corr: torch.Tensor, extra: torch.Tensor) -> torch.Tensor:
        c = F.relu(self.c2(F.relu(self.c1(corr))))
        fv = torch.cat([flow, extra], 1)
        f = F.relu(self.f2(F.relu(self.f1(fv))))
        return torch.cat([F.relu(self.out(torch.cat([c, f], 1))), fv], 1)


class ConvGRU(nn.Module):
    """h' = (1 − z) h + z tanh(W_q [r h, x]) with z, r = σ(W [h, x]) (3×3 convolutions)."""

    def __init__(self, hidden: int, inp: int) -> None:
        super().__init__()
        self.zr = nn.Conv2d(hidden + inp, 2 * hidden, 3, padding=1)
        self.q = nn.Conv2d(hidden + inp, hidden, 3, padding=1)

    def forward(self, h: torch.Tensor, x: torch.Tensor) -> torch.Tensor:
        z, r = torch.sigmoid(self.zr(torch.cat([h, x], 1))).chunk(2, 1)
        q = torch.tanh(self.q(torch.cat([r * h, x], 1)))
        return (1 - z) * h + z * q


class Head(nn.Module):
    """Two 3×3 convolutions: hidden → ``out`` channels."""

    def __init__(self, hidden: int, out: int, mid: int = 128, scale: float = 1.0) -> None:
        super().__init__()
        self.c1 = nn.Conv2d(hidden, mid, 3, padding=1)
        self.c2 = nn.Conv2d(mid, out, 3, padding=1)
        self.scale = scale

    def forward(self, h: torch.Tensor) -> torch.Tensor:
        return self.scale * self.c2(F.relu(self.c1(h)))


def convex_upsample(
    x: torch.Tensor,  # [B, C, h, w]
    mask: torch.Tensor,  # [B, 9·f², h, w] logits
    factor: int = 8,
) -> torch.Tensor:  # [B, C, f·h, f·w]
    """Each fine pixel is a softmax-weighted combination of the 3×3 coarse neighbours of its cell.

    Borders replicate the edge cells (RAFT pads with zeros, which drags border flow towards 0).
    """
    B, C, h, w = x.shape
    m = torch.softmax(mask.view(B, 1, 9, factor, factor, h, w), dim=2)
    nb = F.unfold(F.pad(x, (1, 1, 1, 1), mode="replicate"), 3).view(B, C, 9, 1, 1, h, w)
    up = (m * nb).sum(2)  # [B, C, f, f, h, w]
    return up.permute(0, 1, 4, 2, 5, 3).reshape(B, C, factor * h, factor * w)
