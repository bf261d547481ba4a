"""The D3D-PT network (GS-DiT §3.1): RAFT-style refinement of dense 3D tracks against a reference frame.

Given the reference frame (the query frame q), a target frame t, both depth maps and an initial dense
track x_t (from :mod:`gsdit.tracking.init`), the network iterates at 1/8 resolution

    m = MotionEnc(f_{i−1}, Corr(x_{i−1}), v_{i−1});  net = ConvGRU(net, [inp, m]);
    f_i = f_{i−1} + FlowHead(net);  v_i = v_{i−1} + VisHead(net)
    (D3D-PT)  ℓ_i = ℓ_{i−1} + DepthBranch(m, target log-depth pyramid at x_i)      (depth_branch.py)

and upsamples the *change* of flow, visibility logit and depth to full resolution by convex combination,
adding it to the full-resolution initialisation: the last layers of the heads start at zero, so an
untrained update returns the initial tracks exactly and training only has to learn corrections. Depth
enters as ℓ = log(D / s), s = median reference depth, and leaves as s·exp(ℓ); the initial depth is the
reference depth at the query pixel, d_t = D_q(x_q), the initial visibility v_t = 1 (logit ``vis_init``).

``variant="rgbd_raft"`` is the paper's ablation: ℓ is concatenated to RGB at the encoders' input, and the
flow head predicts (Δx, Δy, Δℓ) — one tightly coupled update, no depth branch.

Positions: the public tensors use continuous pixels (centre of pixel (i, j) at (j + 0.5, i + 0.5)); at
1/8 resolution, cell k is centred on full-resolution pixel 8k + 4.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import torch
import torch.nn.functional as F
from torch import nn

from gsdit.tracking.corr import CorrPyramid
from gsdit.tracking.depth_branch import DepthBranch, LogDepthPyramid
from gsdit.tracking.encoder import Encoder
from gsdit.tracking.update import ConvGRU, Head, MotionEncoder, convex_upsample

__all__ = ["D3DPTConfig", "D3DPT", "VARIANTS"]

VARIANTS = ("d3dpt", "rgbd_raft")
FACTOR = 8


@dataclass
class D3DPTConfig:
    variant: str = "d3dpt"
    feature_dim: int = 96
    context_dim: int = 64
    hidden_dim: int = 64
    motion_dim: int = 80
    widths: tuple[int, int, int] = (32, 48, 64)
    corr_levels: int = 4
    corr_radius: int = 3
    depth_levels: int = 4
    depth_radius: int = 4
    iters: int = 8
    vis_init: float = 3.0  # initial visibility logit (σ(3) ≈ 0.95: "v_t = 1")

    def __post_init__(self) -> None:
        if self.variant not in VARIANTS:
            raise ValueError(f"variant must be one of {VARIANTS}, got {self.variant!r}")
        self.widths = tuple(int(w) for w in self.widths)

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> D3DPTConfig:
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = set(d) - names
        if unknown:
            raise ValueError(f"unknown D3D-PT config keys: {', '.join(sorted(unknown))}")
        return cls(**d)


def _log_depth(depth: torch.Tensor, scale: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """ℓ = log(D / s) [B, 1, H, W] (0 where D has no measurement) and its validity."""
    valid = torch.isfinite(depth) & (depth > 0)
    d = torch.where(valid, depth, torch.ones_like(depth))
    ell = torch.log(d / scale.view(-1, 1, 1)).clamp(-4.0, 4.0)
    return torch.where(valid, ell, torch.zeros_like(ell))[:, None], valid[:, None]


def depth_scale(depth: torch.Tensor) -> torch.Tensor:  # [B, H, W] → [B] median of valid depth (1 if none)
    out = []
    for d in depth:
        v = d[torch.isfinite(d) & (d > 0)]
        out.append(v.median() if v.numel() else torch.ones((), dtype=d.dtype, device=d.device))
    return torch.stack(out)


class D3DPT(nn.Module):
    def __init__(self, cfg: D3DPTConfig | None = None) -> None:
        super().__init__()
        self.cfg = cfg = cfg or D3DPTConfig()
        rgbd = cfg.variant == "rgbd_raft"
        c_in = 4 if rgbd else 3
        self.fnet = Encoder(c_in, cfg.feature_dim, cfg.widths, norm="instance")
        n_hidden = 1 if rgbd else 2
        self.cnet = Encoder(c_in, n_hidden * cfg.hidden_dim + cfg.context_dim, cfg.widths, norm="group")
        corr_ch = cfg.corr_levels * (2 * cfg.corr_radius + 1) ** 2
        extra = 2 if rgbd else 1  # visibility (+ Δℓ for the tightly coupled ablation)
        self.motion = MotionEncoder(corr_ch, cfg.motion_dim, extra=extra)
        self.gru = ConvGRU(cfg.hidden_dim, cfg.context_dim + cfg.motion_dim)
        self.flow_head = Head(cfg.hidden_dim, 3 if rgbd else 2)
        self.vis_head = Head(cfg.hidden_dim, 1, mid=64)
        self.mask_head = Head(cfg.hidden_dim, 9 * FACTOR * FACTOR, mid=128, scale=0.25)
        self.depth = None
        if not rgbd:
            crop_ch = 2 * cfg.depth_levels * (2 * cfg.depth_radius + 1) ** 2
            self.depth = DepthBranch(cfg.motion_dim, cfg.context_dim, cfg.hidden_dim, crop_ch)
        heads = [self.flow_head, self.vis_head] + ([] if self.depth is None else [self.depth.head])
        for head in heads:  # untrained updates change nothing: the output starts at the initialisation
            nn.init.zeros_(head.c2.weight)
            nn.init.zeros_(head.c2.bias)

    @property
    def min_size(self) -> int:
        """Smallest frame side (px) the network accepts: 2^(L−1) cells at 1/8 for L correlation levels."""
        return FACTOR * 2 ** (self.cfg.corr_levels - 1)

    @property
    def rgbd(self) -> bool:
        return self.cfg.variant == "rgbd_raft"

    def _input(self, frames: torch.Tensor, ell: torch.Tensor) -> torch.Tensor:
        x = 2 * frames - 1
        return torch.cat([x, ell], 1) if self.rgbd else x

    def encode_reference(
        self,
        frames: torch.Tensor,  # [n, 3, H, W] in [0, 1], H, W multiples of 8
        depth: torch.Tensor,  # [n, H, W] metres (0 = none)
    ) -> dict[str, torch.Tensor]:
        scale = depth_scale(depth)
        ell, valid = _log_depth(depth, scale)
        x = self._input(frames, ell)
        c = self.cnet(x)
        H = self.cfg.hidden_dim
        out = {"fmap": self.fnet(x), "scale": scale, "ell": ell, "valid": valid}
        out["net"] = torch.tanh(c[:, :H])
        if self.rgbd:
            out["inp"] = F.relu(c[:, H:])
        else:
            out["net_d"] = torch.tanh(c[:, H : 2 * H])
            out["inp"] = F.relu(c[:, 2 * H :])
        return out

    def forward(
        self,
        ref: dict[str, torch.Tensor],  # encode_reference output for n references
        ref_index: torch.Tensor,  # [B] long: the reference of each target
        frames: torch.Tensor,  # [B, 3, H, W] target frames in [0, 1]
        depth: torch.Tensor,  # [B, H, W] target depth maps (metres, 0 = none)
        init_xy: torch.Tensor,  # [B, H, W, 2] initial positions in the target frame (continuous px)
        iters: int | None = None,
        all_iters: bool = False,
    ) -> list[
        dict[str, torch.Tensor]
    ]:  # per returned iteration: xy [B,H,W,2], depth, log depth, vis_logit [B,H,W]
        iters = self.cfg.iters if iters is None else int(iters)
        B, _, Hf, Wf = frames.shape
        if Hf % FACTOR or Wf % FACTOR:
            raise ValueError(f"frame size {Hf}x{Wf} must be a multiple of {FACTOR} (the predictor pads)")
        h, w = Hf // FACTOR, Wf // FACTOR
        if min(h, w) < 2 ** (self.cfg.corr_levels - 1):  # every pyramid level needs at least one cell
            raise ValueError(
                f"frame size {Hf}x{Wf} is too small for {self.cfg.corr_levels} correlation levels: "
                f"needs at least {self.min_size} px per side (the predictor pads)"
            )
        scale = ref["scale"][ref_index]
        ell_t, valid_t = _log_depth(depth, scale)
        fmap_t = self.fnet(self._input(frames, ell_t))
        fmap_r = ref["fmap"][ref_index]
        corr = CorrPyramid(fmap_r, fmap_t, self.cfg.corr_levels, self.cfg.corr_radius)
        net, inp = ref["net"][ref_index], ref["inp"][ref_index]
        ell0 = ref["ell"][ref_index]  # [B, 1, H, W] ℓ_init = ℓ_q(x_q)
        ell0_c = F.avg_pool2d(ell0, FACTOR)

        ys, xs = torch.meshgrid(
            torch.arange(Hf, device=frames.device, dtype=frames.dtype),
            torch.arange(Wf, device=frames.device, dtype=frames.dtype),
            indexing="ij",
        )
        grid = torch.stack([xs + 0.5, ys + 0.5], -1)  # [H, W, 2] continuous px
        flow0 = (init_xy - grid).permute(0, 3, 1, 2)  # [B, 2, H, W] px
        cy, cx = torch.meshgrid(
            torch.arange(h, device=frames.device, dtype=frames.dtype),
            torch.arange(w, device=frames.device, dtype=frames.dtype),
            indexing="ij",
        )
        coords0 = torch.stack([cx, cy])[None].expand(B, -1, -1, -1)
        coords_init = coords0 + F.avg_pool2d(flow0, FACTOR) / FACTOR
        coords1 = coords_init
        vis = torch.zeros((B, 1, h, w), device=frames.device, dtype=frames.dtype)  # logit − vis_init
        dl = torch.zeros((B, 1, h, w), device=frames.device, dtype=frames.dtype)  # ℓ − ℓ_init at 1/8
        if self.depth is not None:
            pyr = LogDepthPyramid(ell_t, valid_t, self.cfg.depth_levels, self.cfg.depth_radius)
            net_d = ref["net_d"][ref_index]

        outs = []
        for it in range(iters):
            coords1 = coords1.detach()
            dl = dl.detach()
            flow = coords1 - coords0
            v = torch.sigmoid(vis + self.cfg.vis_init)
            extra = v if self.depth is not None else torch.cat([v, dl], 1)
            m = self.motion(flow, corr(coords1), extra)
            net = self.gru(net, torch.cat([inp, m], 1))
            delta = self.flow_head(net)
            vis = vis + self.vis_head(net)
            coords1 = coords1 + delta[:, :2]
            if self.depth is None:
                dl = dl + delta[:, 2:3]
            else:
                xy_fine = FACTOR * coords1 + (FACTOR - 1) / 2  # integer-centred full-resolution position
                crops = pyr(xy_fine, ell0_c + dl)
                net_d, ddl = self.depth(net_d, inp, m, dl, crops)
                dl = dl + ddl
            if all_iters or it == iters - 1:
                mask = self.mask_head(net)
                up = convex_upsample(torch.cat([FACTOR * (coords1 - coords_init), dl, vis], 1), mask, FACTOR)
                xy = init_xy + up[:, :2].permute(0, 2, 3, 1)
                logd = torch.log(scale).view(-1, 1, 1) + (ell0 + up[:, 2:3])[:, 0]  # log metres
                outs.append(
                    {
                        "xy": xy,
                        "logd": logd,
                        "depth": torch.exp(logd),
                        "vis_logit": self.cfg.vis_init + up[:, 3],
                    }
                )
        return outs
