"""The D3D-PT network (GS-DiT §3.1): RAFT-style refinement of dense 3D tracks against a reference frame.

Given the reference frame (the query frame q), a target frame t, both depth maps and an initial dense
track x_t (from :mod:`gsdit.tracking.init`), the network iterates at 1/8 resolution

    m = MotionEnc(f_{i−1}, Corr(x_{i−1}), v_{i−1});  net = ConvGRU(net, [inp, m]);
    f_i = f_{i−1} + FlowHead(net);  v_i = v_{i−1} + VisHead(net)
    (D3D-PT)  ℓ_i = ℓ_{i−1} + DepthBranch(m, target log-depth pyramid at x_i)      (depth_branch.py)

and upsamples the *change* of flow, visibility logit and depth to full resolution by convex combination,
adding it to the full-resolution initialisation: the last layers of the heads start at zero, so an
untrained update returns the initial tracks exactly and training only has to learn corrections. Depth
enters as ℓ = log(D / s), s = median reference depth, and leaves as s·exp(ℓ).

Initial depth (``depth_init``). The paper initialises d_t = D_q(x_q), the reference depth of the query
pixel (``"reference"``). The default ``"target"`` starts instead from the target depth map read (nearest
pixel) at the track, d_t = D_t(x_t), and the depth branch learns the offset from it (zero for a visible
point; the depth behind the occluder for a hidden one); where the target has no measurement it falls back
to D_q(x_q). The full-resolution output reads D_t at the *final* track, so a visible point gets its depth
to the precision of the depth map instead of a coarse 1/8-resolution regression. Measured on the
held-out synthetic seeds 0–1 after 200 steps: 3D-AJ 48.4 with the regressed depth vs 73.7 reading it at the
same tracks (benchmarks/results/track.md has the trained numbers); 3D-AJ's 1-px radius is ~0.5 % of the
depth, finer than a regressed log-depth gets in a short training.

``variant="rgbd_raft"`` is the paper's ablation: ℓ is concatenated to RGB at the encoders' input, and the
flow head predicts (Δx, Δy, Δℓ) — one tightly coupled update, no depth branch; it starts from the same
initial depth, so the ablation differs only in the coupling.

Positions: the public tensors use continuous pixels (centre of pixel (i, j) at (j + 0.5, i + 0.5)); at
1/8 resolution, cell k is centred on full-resolution pixel 8k + 4.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import torch
import torch.nn.functional as F
from torch import nn

from gsdit.core.depth import valid_depth
from gsdit.errors import InputError
from gsdit.tracking.corr import CorrPyramid
from gsdit.tracking.depth_branch import DepthBranch, LogDepthPyramid
from gsdit.tracking.encoder import Encoder
from gsdit.tracking.options import check_number
from gsdit.tracking.update import ConvGRU, Head, MotionEncoder, convex_upsample

__all__ = ["D3DPTConfig", "D3DPT", "VARIANTS", "DEPTH_INITS", "read_nearest"]

VARIANTS = ("d3dpt", "rgbd_raft")
DEPTH_INITS = ("target", "reference")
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
    depth_init: str = "target"  # "target": D_t read at the track; "reference": the paper's D_q(x_q)

    def __post_init__(self) -> None:
        """Every value of the right type and range; :class:`InputError` (a ValueError) names the key."""
        if self.variant not in VARIANTS:
            raise InputError(f"D3D-PT config variant must be one of {VARIANTS}, got {self.variant!r}")
        if self.depth_init not in DEPTH_INITS:
            raise InputError(
                f"D3D-PT config depth_init must be one of {DEPTH_INITS}, got {self.depth_init!r}"
            )
        for name in ("feature_dim", "context_dim", "hidden_dim", "motion_dim", "corr_levels", "depth_levels"):
            setattr(self, name, check_number("D3D-PT config", name, getattr(self, name), True, 1))
        for name in ("corr_radius", "depth_radius"):
            setattr(self, name, check_number("D3D-PT config", name, getattr(self, name), True, 0))
        self.iters = check_number("D3D-PT config", "iters", self.iters, True, 1)
        self.vis_init = check_number("D3D-PT config", "vis_init", self.vis_init, False, -math.inf)
        w = self.widths
        if not isinstance(w, list | tuple) or len(w) != 3:
            raise InputError(f"D3D-PT config widths must be three positive integers, got {w!r}")
        self.widths = tuple(check_number("D3D-PT config", "widths", v, True, 1) for v in w)

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> D3DPTConfig:
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = set(d) - names
        if unknown:
            raise InputError(f"unknown D3D-PT config keys: {', '.join(sorted(unknown))}")
        return cls(**d)


def _log_depth(depth: torch.Tensor, scale: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """ℓ = log(D / s) [B, 1, H, W] (0 where D has no measurement) and its validity."""
    valid = valid_depth(depth)
    d = torch.where(valid, depth, torch.ones_like(depth))
    ell = torch.log(d / scale.view(-1, 1, 1)).clamp(-4.0, 4.0)
    return torch.where(valid, ell, torch.zeros_like(ell))[:, None], valid[:, None]


def read_nearest(
    ell: torch.Tensor,  # [B, 1, H, W] log depth
    valid: torch.Tensor,  # [B, 1, H, W] bool
    xy: torch.Tensor,  # [B, H', W', 2] continuous positions
) -> tuple[torch.Tensor, torch.Tensor]:  # value [B, H', W'], ok [B, H', W'] (inside and measured)
    """The depth of the pixel containing each position (nearest: no blend of fore- and background)."""
    B, _, H, W = ell.shape
    x, y = xy[..., 0], xy[..., 1]
    inside = torch.isfinite(x) & torch.isfinite(y) & (x >= 0) & (x < W) & (y >= 0) & (y < H)
    j = torch.nan_to_num(x).floor().long().clamp(0, W - 1)
    i = torch.nan_to_num(y).floor().long().clamp(0, H - 1)
    flat = (i * W + j).reshape(B, -1)
    val = torch.gather(ell.reshape(B, -1), 1, flat).reshape(x.shape)
    ok = torch.gather(valid.reshape(B, -1), 1, flat).reshape(x.shape) & inside
    return val, ok


def depth_scale(depth: torch.Tensor) -> torch.Tensor:  # [B, H, W] → [B] median of valid depth (1 if none)
    out = []
    for d in depth:
        v = d[valid_depth(d)]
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
        dl = torch.zeros((B, 1, h, w), device=frames.device, dtype=frames.dtype)  # ℓ − base at 1/8
        target_init = self.cfg.depth_init == "target"
        if self.depth is not None:
            pyr = LogDepthPyramid(ell_t, valid_t, self.cfg.depth_levels, self.cfg.depth_radius)
            net_d = ref["net_d"][ref_index]
        reader = LogDepthPyramid(ell_t, valid_t, levels=1, radius=0) if target_init else None

        def base_coarse(coords: torch.Tensor) -> torch.Tensor:  # [B, 1, h, w] ℓ the offset dl is added to
            if reader is None:
                return ell0_c
            xy_fine = FACTOR * coords + (FACTOR - 1) / 2
            read = reader(xy_fine, torch.zeros_like(dl))  # [B, 2, h, w]: value, mask
            return torch.where(read[:, 1:] > 0.5, read[:, :1], ell0_c)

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
                crops = pyr(xy_fine, base_coarse(coords1) + dl)
                net_d, ddl = self.depth(net_d, inp, m, dl, crops)
                dl = dl + ddl
            if all_iters or it == iters - 1:
                mask = self.mask_head(net)
                up = convex_upsample(torch.cat([FACTOR * (coords1 - coords_init), dl, vis], 1), mask, FACTOR)
                xy = init_xy + up[:, :2].permute(0, 2, 3, 1)
                base = ell0[:, 0]
                if target_init:  # the target depth at the track where it has one, else D_q(x_q)
                    read, ok = read_nearest(ell_t, valid_t, xy.detach())
                    base = torch.where(ok, read, base)
                logd = torch.log(scale).view(-1, 1, 1) + base + up[:, 2]  # log metres
                outs.append(
                    {
                        "xy": xy,
                        "logd": logd,
                        "depth": torch.exp(logd),
                        "vis_logit": self.cfg.vis_init + up[:, 3],
                    }
                )
        return outs
