"""D3D-PT encoders (RAFT, Teed & Deng 2020): a siamese feature encoder and a context encoder at 1/8.

Both are the same residual CNN — a 7×7 stride-2 stem, three stages of two residual blocks (strides 1, 2,
2) and a 1×1 projection — differing in their normalisation: instance norm for the siamese features
(correlation should not depend on global contrast), none for the context (it carries absolute cues).
"""

from __future__ import annotations

import torch
from torch import nn

__all__ = ["ResidualBlock", "Encoder"]


def _norm(kind: str, channels: int) -> nn.Module:
    if kind == "instance":
        return nn.InstanceNorm2d(channels)
    if kind == "group":
        return nn.GroupNorm(max(1, channels // 8), channels)
    if kind == "none":
        return nn.Identity()
    raise ValueError(f"unknown norm {kind!r}")


class ResidualBlock(nn.Module):
    def __init__(self, c_in: int, c_out: int, stride: int = 1, norm: str = "instance") -> None:
        super().__init__()
        self.conv1 = nn.Conv2d(c_in, c_out, 3, stride=stride, padding=1)
        self.conv2 = nn.Conv2d(c_out, c_out, 3, padding=1)
        self.norm1, self.norm2 = _norm(norm, c_out), _norm(norm, c_out)
        self.relu = nn.ReLU(inplace=True)
        self.down = None
        if stride != 1 or c_in != c_out:
            self.down = nn.Sequential(nn.Conv2d(c_in, c_out, 1, stride=stride), _norm(norm, c_out))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        y = self.relu(self.norm1(self.conv1(x)))
        y = self.relu(self.norm2(self.conv2(y)))
        return self.relu((x if self.down is None else self.down(x)) + y)


class Encoder(nn.Module):
    """[B, C_in, H, W] → [B, C_out, H/8, W/8] (H, W multiples of 8)."""

    def __init__(
        self,
        c_in: int = 3,
        c_out: int = 128,
        widths: tuple[int, int, int] = (32, 48, 64),
        norm: str = "instance",
    ) -> None:
        super().__init__()
        w1, w2, w3 = widths
        self.stem = nn.Sequential(nn.Conv2d(c_in, w1, 7, stride=2, padding=3), _norm(norm, w1), nn.ReLU(True))
        self.layers = nn.Sequential(
            ResidualBlock(w1, w1, 1, norm),
            ResidualBlock(w1, w1, 1, norm),
            ResidualBlock(w1, w2, 2, norm),
            ResidualBlock(w2, w2, 1, norm),
            ResidualBlock(w2, w3, 2, norm),
            ResidualBlock(w3, w3, 1, norm),
        )
        self.out = nn.Conv2d(w3, c_out, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.out(self.layers(self.stem(x)))
