"""The loosely coupled depth branch of D3D-PT (GS-DiT §3.1).

Depth is handled in the log domain relative to the reference frame, ℓ = log(D / s) with s the median of the
reference depth, so the branch is invariant to the global scale of the depth source. A 4-level pyramid of
the target log-depth map (masked average pooling by 1, 2, 4, 8, so holes do not pull depth to 0) is read
on (2r+1)² = 9×9 windows around the tracked position x_t,i; each window is expressed relative to the
current estimate ℓ_t,i−1 and comes with its validity mask. Then

    m^d = MotionEnc_d(m_t,i, ℓ_t,i−1 − ℓ_init, crops),  net_d = ConvGRU_d(net_d, [inp, m^d]),
    ℓ_t,i = ℓ_t,i−1 + DepthHead(net_d).

The branch reads the flow branch's motion features but writes nothing back: the coupling is loose, so a
depth map unlike the training depth (noisy, rescaled, blurred) cannot corrupt the 2D tracking.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from gsdit.tracking.corr import _window, bilinear_sample
from gsdit.tracking.update import ConvGRU, Head

__all__ = ["LogDepthPyramid", "DepthBranch"]


class LogDepthPyramid:
    """Masked log-depth pyramid of a full-resolution depth map and its windowed lookup."""

    def __init__(
        self,
        logd: torch.Tensor,  # [B, 1, H, W] log(D / s); anything where valid is False
        valid: torch.Tensor,  # [B, 1, H, W] bool
        levels: int = 4,
        radius: int = 4,
    ) -> None:
        m = valid.to(logd.dtype)
        v = torch.where(valid, logd, torch.zeros_like(logd))
        self.levels, self.radius = levels, radius
        self.values, self.masks = [v], [m]
        for _ in range(levels - 1):
            num, den = F.avg_pool2d(self.values[-1] * self.masks[-1], 2), F.avg_pool2d(self.masks[-1], 2)
            self.values.append(torch.where(den > 0, num / den.clamp_min(1e-6), torch.zeros_like(num)))
            self.masks.append((den > 0).to(logd.dtype))

    @property
    def channels(self) -> int:
        return 2 * self.levels * (2 * self.radius + 1) ** 2

    def __call__(
        self,
        xy: torch.Tensor,  # [B, 2, h, w] full-resolution positions, integer = pixel centre
        current: torch.Tensor,  # [B, 1, h, w] current ℓ estimate
    ) -> torch.Tensor:  # [B, channels, h, w]
        B, _, h, w = xy.shape
        win = _window(self.radius, xy.device, xy.dtype)
        p = xy.permute(0, 2, 3, 1).reshape(B, h * w, 1, 2)
        out = []
        for lvl, (v, m) in enumerate(zip(self.values, self.masks, strict=True)):
            s = 2**lvl
            pts = ((p - (s - 1) / 2) / s + win.view(1, 1, -1, 2)).reshape(B, -1, 2)
            vm = bilinear_sample(torch.cat([v * m, m], 1), pts)  # [B, 2, h·w·K]
            val, msk = vm[:, :1], vm[:, 1:]
            val = torch.where(msk > 1e-3, val / msk.clamp_min(1e-3), torch.zeros_like(val))
            val = val.reshape(B, h * w, -1) - current.reshape(B, h * w, 1)
            val = val * (msk.reshape(B, h * w, -1) > 1e-3)
            out += [val, msk.reshape(B, h * w, -1)]
        return torch.cat(out, -1).permute(0, 2, 1).reshape(B, -1, h, w)


class DepthBranch(nn.Module):
    """MotionEnc_d + ConvGRU_d + DepthHead (module docstring)."""

    def __init__(self, motion: int, context: int, hidden: int, crop_channels: int) -> None:
        super().__init__()
        self.c1 = nn.Conv2d(crop_channels, 96, 1)
        self.c2 = nn.Conv2d(96, 64, 3, padding=1)
        self.mix = nn.Conv2d(64 + motion + 1, 63, 3, padding=1)
        self.gru = ConvGRU(hidden, context + 64)
        self.head = Head(hidden, 1, mid=96)

    def forward(
        self,
        net: torch.Tensor,  # [B, hidden, h, w]
        inp: torch.Tensor,  # [B, context, h, w]
        motion: torch.Tensor,  # [B, motion, h, w] the flow branch's motion features m_t,i
        dl: torch.Tensor,  # [B, 1, h, w] ℓ_t,i−1 − ℓ_init
        crops: torch.Tensor,  # [B, crop_channels, h, w]
    ) -> tuple[torch.Tensor, torch.Tensor]:  # new net, Δℓ
        c = F.relu(self.c2(F.relu(self.c1(crops))))
        md = torch.cat([F.relu(self.mix(torch.cat([c, motion, dl], 1))), dl], 1)
        net = self.gru(net, torch.cat([inp, md], 1))
        return net, self.head(net)
