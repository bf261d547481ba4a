"""CoTracker3 (Karaev et al. 2024) as an optional sparse source for the D3D-PT initialisation.

An independent PyTorch implementation of the CoTracker3 point tracker ("CoTracker3: Simpler and Better
Point Tracking by Pseudo-Labelling Real Videos") whose module and parameter names and shapes follow the
official ``CoTrackerThreeOffline`` / ``CoTrackerThreeOnline`` state dicts, so the released checkpoints
``scaled_offline.pth`` / ``scaled_online.pth`` load strictly (:func:`load_cotracker3`). Nothing is
downloaded: the user supplies the file.

The network (paper §3), for queries (t_q, x_q) and a video of T frames at the model resolution:

1. Features. A CNN ``fnet`` maps every frame to L2-normalised features at 1/``stride`` resolution, and
   ``corr_levels`` - 1 average poolings make a pyramid.
2. Track features. For each query and pyramid level, the features of the (2r+1)×(2r+1) neighbourhood of
   x_q in frame t_q ("support" features).
3. Iterative update, ``iters`` times: in every frame, the 4D correlation between the query's support
   features and the (2r+1)×(2r+1) neighbourhood of the current estimate x_t — (2r+1)⁴ numbers per level —
   is embedded by ``corr_mlp``; with the visibility and confidence logits and a Fourier encoding of the
   displacements to the previous and the next frame it forms one token per (track, frame); a transformer
   alternating attention over time (per track) and over tracks (through ``num_virtual_tracks`` learnt
   virtual tracks) predicts Δx_t, Δv_t, Δc_t, and x_t ← x_t + Δx_t, v_t ← v_t + Δv_t, c_t ← c_t + Δc_t.
4. Output. Positions x_t·stride in model pixels; visibility σ(v_t) and confidence σ(c_t).

The offline model attends over all frames at once, so a query may sit at any frame and is tracked forward
and backward. The online model slides a window of S = ``window_len`` frames by S/2; each window starts
from the previous window's estimates in the overlap (it tracks forward only).

Coordinates. The model works in the integer-centred convention (the centre of pixel column j is x = j,
``grid_sample`` with ``align_corners=True``) of a video resized to ``model_resolution`` (384×512) with
align-corners bilinear interpolation, which maps pixel centre j of a W-wide frame onto j·(W'−1)/(W−1).
With our pixel-centre convention (centre of column j at x = j + 0.5, DESIGN.md) the exact conversions
are :func:`to_model_xy` and :func:`from_model_xy`.

:func:`cotracker_grid_tracks` returns the same :class:`~gsdit.tracking.init.SparseGridTracks` as
:func:`~gsdit.tracking.init.lk_grid_tracks` (same grid), so DOT's nearest-track interpolation
(:func:`~gsdit.tracking.init.nearest_dense`) works unchanged.
"""

from __future__ import annotations

import logging
import math
import os
import pickle
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F
from torch import Tensor, nn

from gsdit.errors import InputError
from gsdit.tracking.init import SparseGridTracks, grid_points

__all__ = [
    "CoTracker3Config",
    "CoTracker3Offline",
    "CoTracker3Online",
    "load_cotracker3",
    "cotracker_grid_tracks",
    "resize_video",
    "to_model_xy",
    "from_model_xy",
]

logger = logging.getLogger(__name__)

VARIANTS = ("offline", "online")


@dataclass(frozen=True)
class CoTracker3Config:
    """Sizes of a CoTracker3 network; the defaults are those of the released checkpoints."""

    window_len: int = 60
    """S: frames of the stored time embedding (60 in scaled_offline.pth, 16 in scaled_online.pth);
    the online model's sliding window; the offline model interpolates the embedding to T frames."""
    stride: int = 4
    """Feature map resolution is 1/stride of the model resolution."""
    corr_radius: int = 3
    """r: the correlation neighbourhoods are (2r+1)×(2r+1) at every level."""
    corr_levels: int = 4
    """Levels of the feature pyramid."""
    num_virtual_tracks: int = 64
    """Learnt tokens through which tracks attend to one another."""
    model_resolution: tuple[int, int] = (384, 512)
    """(H, W) every video is resized to; also scales the displacement encoding."""
    latent_dim: int = 128
    """Channels of the feature maps."""
    hidden_size: int = 384
    """Width of the update transformer."""
    num_heads: int = 8
    head_dim: int = 48
    time_depth: int = 3
    """Attention layers over time; every time_depth/space_depth-th one is followed by track attention."""
    space_depth: int = 3
    mlp_ratio: float = 4.0
    corr_hidden: int = 384
    """Hidden width of the correlation MLP."""
    corr_dim: int = 256
    """Correlation embedding per pyramid level."""
    add_space_attn: bool = True
    """Attention across tracks (through the virtual tracks); the checkpoints have it."""

    def __post_init__(self) -> None:
        if self.space_depth < 1 or self.time_depth % self.space_depth:
            raise ValueError(
                f"time_depth {self.time_depth} must be a multiple of space_depth {self.space_depth}"
            )
        h, w = self.model_resolution
        if h % self.stride or w % self.stride:
            raise ValueError(
                f"model_resolution {self.model_resolution} must be a multiple of stride {self.stride}"
            )
        if self.window_len < 2:
            raise ValueError(f"window_len must be >= 2, got {self.window_len}")

    @property
    def input_dim(self) -> int:
        """Token size: visibility and confidence logits, corr embeddings, displacement encoding (84)."""
        return 2 + self.corr_levels * self.corr_dim + _POSENC_DIM


# ----------------------------------------------------------------------------------------------------
# Small helpers
# ----------------------------------------------------------------------------------------------------

_POSENC_DEGREES = 10  # Fourier features sin(2^k u), cos(2^k u), k = 0..9, of the 4 displacement numbers
_POSENC_DIM = 4 + 4 * 2 * _POSENC_DEGREES


def _posenc(u: Tensor) -> Tensor:  # [..., D] -> [..., D + 2·10·D]
    """[u, sin(2^k u), cos(2^k u)] with the scale outermost (the order the checkpoints expect)."""
    scales = 2.0 ** torch.arange(_POSENC_DEGREES, dtype=u.dtype, device=u.device)
    ub = (u[..., None, :] * scales[:, None]).flatten(-2)  # [..., 10·D]
    return torch.cat([u, torch.sin(ub), torch.cos(ub)], dim=-1)


def _sincos_1d(dim: int, n: int) -> Tensor:  # [1, n, dim]
    """Sine–cosine embedding of the positions p = 0..n-1: [sin(p ω_k), cos(p ω_k)], ω_k = 10⁴^(−2k/dim)."""
    omega = 1.0 / 10000 ** (torch.arange(dim // 2, dtype=torch.float64) / (dim / 2.0))
    angle = torch.arange(n, dtype=torch.float64)[:, None] * omega
    return torch.cat([torch.sin(angle), torch.cos(angle)], dim=1)[None].float()


def _offsets(r: int, device: torch.device) -> Tensor:  # [(2r+1)², 2]
    """(dx, dy) of a (2r+1)×(2r+1) neighbourhood, dx outermost (this order fixes corr_mlp's inputs)."""
    d = torch.arange(-r, r + 1, dtype=torch.float32, device=device)
    dx, dy = torch.meshgrid(d, d, indexing="ij")
    return torch.stack([dx, dy], dim=-1).reshape(-1, 2)


def _sample(
    feat: Tensor,  # [B, C, h, w]
    xy: Tensor,  # [B, M, 2] in feature pixels, integer-centred (x = j at the centre of column j)
) -> Tensor:  # [B, M, C]
    """Bilinear lookup with border padding (``grid_sample``, ``align_corners=True``)."""
    h, w = feat.shape[-2:]
    scale = xy.new_tensor([2.0 / max(w - 1, 1), 2.0 / max(h - 1, 1)])
    grid = (xy * scale - 1.0)[:, :, None]  # [B, M, 1, 2]
    out = F.grid_sample(feat, grid.to(feat.dtype), mode="bilinear", padding_mode="border", align_corners=True)
    return out[..., 0].transpose(1, 2)


# ----------------------------------------------------------------------------------------------------
# Feature encoder (``fnet``)
# ----------------------------------------------------------------------------------------------------


class _ResidualBlock(nn.Module):
    """Two 3×3 convolutions with instance norm and a (strided 1×1) shortcut."""

    def __init__(self, c_in: int, c_out: int, stride: int) -> None:
        super().__init__()
        self.conv1 = nn.Conv2d(c_in, c_out, 3, padding=1, stride=stride)
        self.conv2 = nn.Conv2d(c_out, c_out, 3, padding=1)
        self.downsample = (
            None
            if stride == 1
            else nn.Sequential(nn.Conv2d(c_in, c_out, 1, stride=stride), nn.InstanceNorm2d(c_out))
        )

    def forward(self, x: Tensor) -> Tensor:
        y = F.relu(F.instance_norm(self.conv1(x)))
        y = F.relu(F.instance_norm(self.conv2(y)))
        return F.relu((x if self.downsample is None else self.downsample(x)) + y)


class _Encoder(nn.Module):
    """Multi-scale CNN: features at 1/2, 1/4, 1/8, 1/16 resized to 1/stride, concatenated and fused."""

    def __init__(self, dim: int, stride: int) -> None:
        super().__init__()
        self.stride = stride
        widths = (dim // 2, dim // 4 * 3, dim, dim)
        self.conv1 = nn.Conv2d(3, widths[0], 7, stride=2, padding=3)
        c = widths[0]
        for i, (w, s) in enumerate(zip(widths, (1, 2, 2, 2), strict=True)):
            setattr(self, f"layer{i + 1}", nn.Sequential(_ResidualBlock(c, w, s), _ResidualBlock(w, w, 1)))
            c = w
        self.conv2 = nn.Conv2d(sum(widths), 2 * dim, 3, padding=1)
        self.conv3 = nn.Conv2d(2 * dim, dim, 1)
        for m in self.modules():
            if isinstance(m, nn.Conv2d):
                nn.init.kaiming_normal_(m.weight, mode="fan_out", nonlinearity="relu")

    def forward(self, x: Tensor) -> Tensor:  # [B, 3, H, W] in [-1, 1] -> [B, dim, H/s, W/s]
        H, W = x.shape[-2:]
        x = F.relu(F.instance_norm(self.conv1(x)))
        scales = []
        for layer in (self.layer1, self.layer2, self.layer3, self.layer4):
            x = layer(x)
            scales.append(x)
        size = (H // self.stride, W // self.stride)
        x = torch.cat([F.interpolate(f, size, mode="bilinear", align_corners=True) for f in scales], dim=1)
        return self.conv3(F.relu(F.instance_norm(self.conv2(x))))


# ----------------------------------------------------------------------------------------------------
# Update transformer (``updateformer``)
# ----------------------------------------------------------------------------------------------------


class _Mlp(nn.Module):
    def __init__(self, c_in: int, c_hidden: int, c_out: int, tanh_gelu: bool) -> None:
        super().__init__()
        self.fc1 = nn.Linear(c_in, c_hidden)
        self.fc2 = nn.Linear(c_hidden, c_out)
        self.act = nn.GELU(approximate="tanh" if tanh_gelu else "none")

    def forward(self, x: Tensor) -> Tensor:
        return self.fc2(self.act(self.fc1(x)))


class _Attention(nn.Module):
    """Multi-head attention softmax(q kᵀ/√d) v with a joint key–value projection."""

    def __init__(self, dim: int, heads: int, head_dim: int) -> None:
        super().__init__()
        self.heads, self.head_dim = heads, head_dim
        self.to_q = nn.Linear(dim, heads * head_dim)
        self.to_kv = nn.Linear(dim, 2 * heads * head_dim)
        self.to_out = nn.Linear(heads * head_dim, dim)

    def forward(
        self,
        x: Tensor,  # [B, N1, dim]
        context: Tensor | None = None,  # [B, N2, dim]; None: self-attention
    ) -> Tensor:  # [B, N1, dim]
        ctx = x if context is None else context
        (B, N1, _), N2 = x.shape, ctx.shape[1]
        h, d = self.heads, self.head_dim
        q = self.to_q(x).view(B, N1, h, d).transpose(1, 2)
        k, v = self.to_kv(ctx).view(B, N2, 2, h, d).permute(2, 0, 3, 1, 4)
        out = F.scaled_dot_product_attention(q, k, v)  # [B, h, N1, d]
        return self.to_out(out.transpose(1, 2).reshape(B, N1, h * d))


class _SelfAttnBlock(nn.Module):
    """Pre-norm transformer block: x + Attn(LN x), then x + MLP(LN x)."""

    def __init__(self, dim: int, heads: int, head_dim: int, mlp_ratio: float) -> None:
        super().__init__()
        self.norm1 = nn.LayerNorm(dim, elementwise_affine=False, eps=1e-6)
        self.attn = _Attention(dim, heads, head_dim)
        self.norm2 = nn.LayerNorm(dim, elementwise_affine=False, eps=1e-6)
        self.mlp = _Mlp(dim, int(dim * mlp_ratio), dim, tanh_gelu=True)

    def forward(self, x: Tensor) -> Tensor:
        x = x + self.attn(self.norm1(x))
        return x + self.mlp(self.norm2(x))


class _CrossAttnBlock(nn.Module):
    """x + Attn(LN x, LN' context), then x + MLP(LN x)."""

    def __init__(self, dim: int, heads: int, head_dim: int, mlp_ratio: float) -> None:
        super().__init__()
        self.norm1 = nn.LayerNorm(dim, elementwise_affine=False, eps=1e-6)
        self.norm_context = nn.LayerNorm(dim)
        self.cross_attn = _Attention(dim, heads, head_dim)
        self.norm2 = nn.LayerNorm(dim, elementwise_affine=False, eps=1e-6)
        self.mlp = _Mlp(dim, int(dim * mlp_ratio), dim, tanh_gelu=True)

    def forward(self, x: Tensor, context: Tensor) -> Tensor:
        x = x + self.cross_attn(self.norm1(x), self.norm_context(context))
        return x + self.mlp(self.norm2(x))


class _UpdateFormer(nn.Module):
    """Tokens [B, N, T, D] → updates [B, N, T, 4] = (Δx, Δy, Δv, Δc) (paper §3, "iterative updates").

    Time attention runs along each track; track attention goes through M virtual tracks: the virtual
    tokens read all point tokens, attend among themselves, and the point tokens read them back, O(N·M).
    """

    def __init__(self, cfg: CoTracker3Config) -> None:
        super().__init__()
        dim, heads, hd, ratio = cfg.hidden_size, cfg.num_heads, cfg.head_dim, cfg.mlp_ratio
        self.input_transform = nn.Linear(cfg.input_dim, dim)
        self.flow_head = nn.Linear(dim, 2)
        self.vis_conf_head = nn.Linear(dim, 2)
        self.virual_tracks = nn.Parameter(
            torch.randn(1, cfg.num_virtual_tracks, 1, dim)
        )  # (sic): checkpoint key
        self.time_blocks = nn.ModuleList(_SelfAttnBlock(dim, heads, hd, ratio) for _ in range(cfg.time_depth))
        self.space_every = 0
        if cfg.add_space_attn:
            n = cfg.space_depth
            self.space_every = cfg.time_depth // n
            self.space_virtual_blocks = nn.ModuleList(_SelfAttnBlock(dim, heads, hd, ratio) for _ in range(n))
            self.space_point2virtual_blocks = nn.ModuleList(
                _CrossAttnBlock(dim, heads, hd, ratio) for _ in range(n)
            )
            self.space_virtual2point_blocks = nn.ModuleList(
                _CrossAttnBlock(dim, heads, hd, ratio) for _ in range(n)
            )
        for m in self.modules():
            if isinstance(m, nn.Linear):
                nn.init.xavier_uniform_(m.weight)
                nn.init.zeros_(m.bias)
        for head in (self.flow_head, self.vis_conf_head):  # small first updates
            nn.init.trunc_normal_(head.weight, std=0.001)

    def forward(self, x: Tensor) -> Tensor:  # [B, N, T, D_in] -> [B, N, T, 4]
        tokens = self.input_transform(x)
        B, N, T, D = tokens.shape
        M = self.virual_tracks.shape[1]
        tokens = torch.cat([tokens, self.virual_tracks.expand(B, M, T, D)], dim=1)  # [B, N+M, T, D]
        j = 0
        for i, block in enumerate(self.time_blocks):
            tokens = block(tokens.reshape(B * (N + M), T, D)).view(B, N + M, T, D)
            if self.space_every and i % self.space_every == 0:
                s = tokens.permute(0, 2, 1, 3).reshape(B * T, N + M, D)
                points, virtual = s[:, :N], s[:, N:]
                virtual = self.space_virtual2point_blocks[j](virtual, points)
                virtual = self.space_virtual_blocks[j](virtual)
                points = self.space_point2virtual_blocks[j](points, virtual)
                tokens = torch.cat([points, virtual], dim=1).view(B, T, N + M, D).permute(0, 2, 1, 3)
                j += 1
        tokens = tokens[:, :N]
        return torch.cat([self.flow_head(tokens), self.vis_conf_head(tokens)], dim=-1)


# ----------------------------------------------------------------------------------------------------
# CoTracker3 networks
# ----------------------------------------------------------------------------------------------------


class _CoTracker3(nn.Module):
    """Parts shared by the offline and the online model (module names = checkpoint keys).

    Symbols: B batch, T frames, N tracks, C = latent_dim, P = (2r+1)² neighbourhood points, L levels.
    ``queries`` [B, N, 3] are (t_q, x_q, y_q) with positions in model pixels, integer-centred.
    """

    def __init__(self, config: CoTracker3Config | None = None) -> None:
        super().__init__()
        self.config = cfg = config or self.default_config()
        self.stride = cfg.stride
        self.model_resolution = tuple(cfg.model_resolution)
        self.fnet = _Encoder(cfg.latent_dim, cfg.stride)
        self.updateformer = _UpdateFormer(cfg)
        p = (2 * cfg.corr_radius + 1) ** 2
        self.corr_mlp = _Mlp(p * p, cfg.corr_hidden, cfg.corr_dim, tanh_gelu=False)
        self.register_buffer("time_emb", _sincos_1d(cfg.input_dim, cfg.window_len))

    @staticmethod
    def default_config() -> CoTracker3Config:
        return CoTracker3Config()

    # 1. Features
    def encode(
        self,
        video: Tensor,  # [B, T, 3, H, W] float in [0, 255], H, W multiples of stride
        chunk: int = 16,  # frames per CNN call (memory only: the CNN works frame by frame)
    ) -> list[Tensor]:  # L × [B, T, C, H/s/2^l, W/s/2^l], unit-norm feature vectors
        B, T, _, H, W = video.shape
        assert H % self.stride == 0 and W % self.stride == 0, (H, W, self.stride)
        flat = video.reshape(B * T, 3, H, W)
        feats = []
        for i in range(0, B * T, chunk):
            f = self.fnet(2.0 * (flat[i : i + chunk] / 255.0) - 1.0)
            f = f / f.square().sum(1, keepdim=True).clamp_min(1e-12).sqrt()
            feats.append(f.to(video.dtype))
        f = torch.cat(feats).view(B, T, -1, H // self.stride, W // self.stride)
        pyramid = [f]
        for _ in range(self.config.corr_levels - 1):
            g = F.avg_pool2d(f.flatten(0, 1), 2, stride=2)
            f = g.view(B, T, *g.shape[1:])
            pyramid.append(f)
        return pyramid

    # 2. Track features
    def _support(
        self,
        pyramid: list[Tensor],  # L × [B, T, C, h, w]
        t_q: Tensor,  # [B, N] long
        xy_q: Tensor,  # [B, N, 2] in level-0 feature pixels
    ) -> list[Tensor]:  # L × [B, N, P, C]: features around x_q in frame t_q
        off = _offsets(self.config.corr_radius, xy_q.device)
        P = off.shape[0]
        out = []
        for lvl, f in enumerate(pyramid):
            B, T, C = f.shape[:3]
            assert int(t_q.min()) >= 0 and int(t_q.max()) < T, (t_q.min(), t_q.max(), T)
            pts = xy_q[:, :, None] / 2**lvl + off  # [B, N, P, 2]
            sup = f.new_zeros(*pts.shape[:3], C)
            for b in range(B):
                for t in torch.unique(t_q[b]).tolist():  # queries grouped by their frame
                    sel = t_q[b] == t
                    found = _sample(f[b, t][None], pts[b, sel].reshape(1, -1, 2))  # [1, n·P, C]
                    sup[b, sel] = found.view(-1, P, C)
            out.append(sup)
        return out

    def _time_embedding(self, T: int, dtype: torch.dtype) -> Tensor:  # [1, T, D]
        """The stored S-frame embedding, linearly resampled to T frames when T ≠ S."""
        if T == self.time_emb.shape[1]:
            return self.time_emb
        emb = F.interpolate(self.time_emb.float().permute(0, 2, 1), size=T, mode="linear")
        return emb.permute(0, 2, 1).to(dtype)

    # 3. Iterative update
    def _refine(
        self,
        pyramid: list[Tensor],  # L × [B, T, C, h, w]
        coords: Tensor,  # [B, T, N, 2] level-0 feature pixels
        support: list[Tensor],  # L × [B, N, P, C]
        vis: Tensor,  # [B, T, N] logits
        conf: Tensor,  # [B, T, N] logits
        iters: int,
    ) -> tuple[Tensor, Tensor, Tensor]:  # coords, vis, conf after ``iters`` updates
        B, T, N, _ = coords.shape
        off = _offsets(self.config.corr_radius, coords.device)
        P = off.shape[0]
        h_m, w_m = self.model_resolution
        scale = coords.new_tensor([w_m, h_m, w_m, h_m]) / self.stride
        time_emb = self._time_embedding(T, coords.dtype)
        for _ in range(iters):
            # 4D correlation of each level: <f_t(x_t + δ), f_q(x_q + δ')> for all δ, δ' -> corr_mlp
            corr = []
            for lvl, (f, sup) in enumerate(zip(pyramid, support, strict=True)):
                C = f.shape[2]
                pts = coords[:, :, :, None] / 2**lvl + off  # [B, T, N, P, 2]
                feat = _sample(f.flatten(0, 1), pts.reshape(B * T, N * P, 2)).view(B, T, N, P, C)
                volume = torch.einsum("btnpc,bnqc->btnpq", feat, sup.to(feat.dtype))
                corr.append(self.corr_mlp(volume.reshape(B, T, N, P * P)))
            # displacements to the next and from the previous frame, normalised by the feature map size
            fwd = F.pad(coords[:, :-1] - coords[:, 1:], (0, 0, 0, 0, 0, 1))
            bwd = F.pad(coords[:, 1:] - coords[:, :-1], (0, 0, 0, 0, 1, 0))
            rel = _posenc(torch.cat([fwd, bwd], dim=-1) / scale)
            x = torch.cat([vis[..., None], conf[..., None], *corr, rel], dim=-1)  # [B, T, N, D]
            x = x.permute(0, 2, 1, 3) + time_emb[:, None]  # [B, N, T, D]
            delta = self.updateformer(x).permute(0, 2, 1, 3).to(coords.dtype)  # [B, T, N, 4]
            coords = coords + delta[..., :2]  # x_t ← x_t + Δx_t
            vis = vis + delta[..., 2]
            conf = conf + delta[..., 3]
        return coords, vis, conf

    def forward(
        self,
        video: Tensor,  # [B, T, 3, H, W] float in [0, 255]
        queries: Tensor,  # [B, N, 3] (t, x, y), model pixels, integer-centred
        iters: int = 4,
    ) -> tuple[Tensor, Tensor, Tensor]:  # xy [B, T, N, 2] model pixels, visibility, confidence [B, T, N]
        return self.track(self.encode(video), queries, iters)

    def track(self, pyramid: list[Tensor], queries: Tensor, iters: int = 4) -> tuple[Tensor, Tensor, Tensor]:
        raise NotImplementedError


class CoTracker3Offline(_CoTracker3):
    """CoTracker3, offline: all T frames at once, queries at any frame (``scaled_offline.pth``)."""

    def track(
        self,
        pyramid: list[Tensor],  # from :meth:`encode`: L × [B, T, C, h, w]
        queries: Tensor,  # [B, N, 3] (t, x, y), model pixels
        iters: int = 4,
    ) -> tuple[Tensor, Tensor, Tensor]:  # xy [B, T, N, 2] model pixels, visibility, confidence [B, T, N]
        B, T = pyramid[0].shape[:2]
        N = queries.shape[1]
        t_q = queries[..., 0].long()
        xy_q = queries[..., 1:3].to(pyramid[0].dtype) / self.stride
        support = self._support(pyramid, t_q, xy_q)
        coords = xy_q[:, None].expand(B, T, N, 2)  # every frame starts at the query position
        zeros = coords.new_zeros(B, T, N)
        coords, vis, conf = self._refine(pyramid, coords, support, zeros, zeros, iters)
        return coords * self.stride, torch.sigmoid(vis), torch.sigmoid(conf)


class CoTracker3Online(_CoTracker3):
    """CoTracker3, online: windows of S frames sliding by S/2 (state dict of ``scaled_online.pth``).

    :meth:`track` runs the windows over a whole video (the official online model's non-streaming pass):
    a window starts, for tracks queried before its overlap with the previous window, from the previous
    window's estimates there (the last one repeated to the window's end); tracks queried after the
    window's end take part with zero features. Tracks are only meaningful from their query frame on.
    """

    @staticmethod
    def default_config() -> CoTracker3Config:
        return CoTracker3Config(window_len=16)

    def track(
        self,
        pyramid: list[Tensor],  # from :meth:`encode`: L × [B, T, C, h, w]
        queries: Tensor,  # [B, N, 3] (t, x, y), model pixels
        iters: int = 4,
    ) -> tuple[Tensor, Tensor, Tensor]:  # xy [B, T, N, 2] model pixels, visibility, confidence [B, T, N]
        B, T = pyramid[0].shape[:2]
        N = queries.shape[1]
        S = self.config.window_len
        step = S // 2
        pad = (S - T % S) % S  # the video is padded by its last frame to whole windows
        if pad:
            pyramid = [torch.cat([f, f[:, -1:].expand(-1, pad, -1, -1, -1)], dim=1) for f in pyramid]
        t_q = queries[..., 0].long()
        xy_q = queries[..., 1:3].to(pyramid[0].dtype) / self.stride
        support = self._support(pyramid, t_q, xy_q)

        xy_out = xy_q.new_zeros(B, T, N, 2)
        vis_out, conf_out = xy_q.new_zeros(B, T, N), xy_q.new_zeros(B, T, N)
        coords = xy_q[:, None].expand(B, S, N, 2)
        vis, conf = xy_q.new_zeros(B, S, N), xy_q.new_zeros(B, S, N)
        n_windows = max(1, (T - S + step - 1) // step + 1)
        for ind in range(0, step * n_windows, step):
            if ind > 0:
                overlap = S - step
                known = (t_q < ind + overlap)[:, None]  # [B, 1, N]

                def carry(a: Tensor) -> Tensor:  # [B, overlap, ...] -> [B, S, ...], last frame repeated
                    return torch.cat([a, a[:, -1:].expand(-1, step, *a.shape[2:])], dim=1)

                coords = torch.where(
                    known[..., None], carry(xy_out[:, ind : ind + overlap] / self.stride), coords
                )
                vis = torch.where(known, carry(vis_out[:, ind : ind + overlap]), vis)
                conf = torch.where(known, carry(conf_out[:, ind : ind + overlap]), conf)
            active = (t_q < ind + S)[:, :, None, None]  # [B, N, 1, 1]
            window = [f[:, ind : ind + S] for f in pyramid]
            c, v, k = self._refine(window, coords, [s * active for s in support], vis, conf, iters)
            n = min(T - ind, S)
            xy_out[:, ind : ind + n] = c[:, :n] * self.stride
            vis_out[:, ind : ind + n] = v[:, :n]
            conf_out[:, ind : ind + n] = k[:, :n]
        return xy_out, torch.sigmoid(vis_out), torch.sigmoid(conf_out)


# ----------------------------------------------------------------------------------------------------
# Checkpoints
# ----------------------------------------------------------------------------------------------------


def _read_state(p: Path) -> dict[str, Tensor]:
    if p.suffix == ".safetensors":
        from safetensors import SafetensorError
        from safetensors.torch import load_file

        try:
            obj = load_file(str(p))
        except (SafetensorError, OSError) as e:
            raise InputError(f"{p}: not a readable safetensors file ({e})") from None
    else:
        try:
            obj = torch.load(p, map_location="cpu", weights_only=True)
        except (pickle.UnpicklingError, RuntimeError, EOFError, OSError, ValueError) as e:
            msg = " ".join(str(e).split())[:200]
            raise InputError(f"{p}: not a readable PyTorch checkpoint ({type(e).__name__}: {msg})") from None
    if isinstance(obj, dict) and isinstance(obj.get("model"), dict):
        obj = obj["model"]
    if not isinstance(obj, dict) or not obj or not all(isinstance(v, Tensor) for v in obj.values()):
        raise InputError(f"{p}: not a state dict (a mapping of names to tensors, or {{'model': state dict}})")
    return {(k[len("module.") :] if k.startswith("module.") else k): v for k, v in obj.items()}


def load_cotracker3(
    path: str | os.PathLike,
    device: str | torch.device | None = None,
    variant: str | None = None,
    config: CoTracker3Config | None = None,
) -> CoTracker3Offline | CoTracker3Online:
    """A CoTracker3 network in eval mode with the weights of ``path``, loaded strictly.

    ``path``: a ``.pth`` (a state dict or ``{"model": state dict}``, optionally with DDP's ``module.``
    prefix; read with ``weights_only=True``) or a ``.safetensors`` file. ``variant``: ``"offline"`` or
    ``"online"``; None: ``"online"`` when the file name contains "online", else ``"offline"``.
    ``config``: the network sizes; None: the released checkpoints' sizes, with ``window_len`` read from
    the file's time embedding. ``device``: default CUDA when available, else CPU.
    Every key of the network must be in the file with the same shape and the file may hold no other key;
    otherwise :class:`InputError` names the file and the first offending key.
    """
    p = Path(path)
    if not p.is_file():
        raise InputError(f"CoTracker3 weights not found: {p}")
    if variant is None:
        variant = "online" if "online" in p.name.lower() else "offline"
    if variant not in VARIANTS:
        raise InputError(f"CoTracker3 variant must be one of {', '.join(VARIANTS)}, got {variant!r}")
    state = _read_state(p)
    cls = CoTracker3Online if variant == "online" else CoTracker3Offline
    if config is None:
        config = cls.default_config()
        emb = state.get("time_emb")
        if emb is not None and emb.ndim == 3 and emb.shape[1] >= 2:
            config = replace(config, window_len=int(emb.shape[1]))
    model = cls(config)
    expected = model.state_dict()
    missing = [k for k in expected if k not in state]
    unexpected = [k for k in state if k not in expected]
    mismatched = [k for k in expected if k in state and tuple(state[k].shape) != tuple(expected[k].shape)]
    if missing or unexpected or mismatched:
        counts = f"{len(missing)} missing, {len(unexpected)} unexpected, {len(mismatched)} mismatched"
        # the first offending key in the network's order, then the file's extra keys
        k = next((k for k in expected if k in missing or k in mismatched), None)
        if k is None:
            first = f"unexpected key {unexpected[0]!r}"
        elif k not in state:
            first = f"missing key {k!r}"
        else:
            first = f"shape of {k!r} is {tuple(state[k].shape)}, expected {tuple(expected[k].shape)}"
        raise InputError(
            f"{p}: not a CoTracker3 {variant} checkpoint of this configuration: {first} ({counts})"
        )
    model.load_state_dict(state, strict=True)
    dev = torch.device(device or ("cuda" if torch.cuda.is_available() else "cpu"))
    logger.info("loaded CoTracker3 %s (window %d) from %s", variant, config.window_len, p)
    return model.to(dev).eval()


# ----------------------------------------------------------------------------------------------------
# Coordinates and resizing
# ----------------------------------------------------------------------------------------------------


def _scales(image_hw: tuple[int, int], model_hw: tuple[int, int]) -> np.ndarray:  # [2] model px per image px
    (H, W), (h, w) = image_hw, model_hw
    if min(H, W, h, w) < 2:
        raise InputError(f"image {H}x{W} and model {h}x{w} must be at least 2 px on each side")
    return np.array([(w - 1) / (W - 1), (h - 1) / (H - 1)])


def to_model_xy(
    xy: np.ndarray,  # [..., 2] our pixel-centre coordinates in an H×W image
    image_hw: tuple[int, int],
    model_hw: tuple[int, int],
) -> np.ndarray:  # [..., 2] float64 integer-centred coordinates in the resized (model_hw) video
    """x' = (x − ½)·(W'−1)/(W−1): pixel centres j + ½ map to the align-corners resize of column j."""
    return (np.asarray(xy, np.float64) - 0.5) * _scales(image_hw, model_hw)


def from_model_xy(
    xy: np.ndarray,  # [..., 2] integer-centred coordinates in the resized (model_hw) video
    image_hw: tuple[int, int],
    model_hw: tuple[int, int],
) -> np.ndarray:  # [..., 2] float64 pixel-centre coordinates in the H×W image
    """The inverse of :func:`to_model_xy`: x = x'·(W−1)/(W'−1) + ½."""
    return np.asarray(xy, np.float64) / _scales(image_hw, model_hw) + 0.5


def resize_video(
    frames: np.ndarray,  # [T, H, W, 3] uint8
    model_hw: tuple[int, int],
    device: str | torch.device = "cpu",
    chunk: int = 16,
) -> Tensor:  # [1, T, 3, h, w] float32 in [0, 255]
    """Align-corners bilinear resize to the model resolution (the official predictor's)."""
    T = frames.shape[0]
    out = torch.empty((1, T, 3, *model_hw), dtype=torch.float32, device=device)
    for i in range(0, T, chunk):
        x = torch.from_numpy(np.ascontiguousarray(frames[i : i + chunk])).to(device)
        x = x.permute(0, 3, 1, 2).float()
        if tuple(x.shape[-2:]) != tuple(model_hw):
            x = F.interpolate(x, size=tuple(model_hw), mode="bilinear", align_corners=True)
        out[0, i : i + x.shape[0]] = x
    return out


# ----------------------------------------------------------------------------------------------------
# Grid tracks for the D3D-PT initialisation
# ----------------------------------------------------------------------------------------------------


def _track_chunked(
    model: CoTracker3Offline | CoTracker3Online,
    pyramid: list[Tensor],
    queries: Tensor,  # [N, 3] model coordinates
    iters: int,
    chunk: int,
) -> tuple[np.ndarray, np.ndarray]:  # xy [T, N, 2] model pixels, visibility·confidence [T, N]
    """Tracks in ``ceil(N / chunk)`` interleaved subsets: each one covers the whole frame, as the
    official dense mode's sub-grids do, so the joint (track-attention) context stays global."""
    T, N = pyramid[0].shape[1], queries.shape[0]
    xy = np.zeros((T, N, 2), np.float32)
    score = np.zeros((T, N), np.float32)
    n_chunks = max(1, math.ceil(N / chunk))
    for k in range(n_chunks):
        idx = torch.arange(k, N, n_chunks)
        c, v, conf = model.track(pyramid, queries[idx][None], iters)
        xy[:, idx.numpy()] = c[0].float().cpu().numpy()
        score[:, idx.numpy()] = (v[0] * conf[0]).float().cpu().numpy()
    return xy, score


def cotracker_grid_tracks(
    frames: np.ndarray,  # [T, H, W, 3] uint8
    query_frame: int,
    stride: int,
    model: CoTracker3Offline | CoTracker3Online,
    device: str | torch.device | None = None,
    iters: int = 6,
    chunk: int = 1024,
    threshold: float = 0.6,
    amp: bool = False,
) -> SparseGridTracks:
    """CoTracker3 tracks of the ``stride``-spaced pixel grid of the query frame (same grid as LK's).

    The video is resized to the model resolution, the grid is tracked ``chunk`` queries at a time (the
    feature pyramid is computed once), and positions are mapped back to our pixel-centre coordinates.
    ``alive``: visibility × confidence > ``threshold`` and inside the frame (0.6 is the official TAP-Vid
    evaluation's and online predictor's threshold of v·c; the official offline predictor uses v > 0.9);
    ``xy`` holds the model's estimate also where a track is not alive. The query frame holds
    the grid exactly and is alive everywhere (as the official predictor sets it). The offline model tracks
    both ways from any query frame; the online one runs forward on frames q..T−1 and on the reversed frames
    q..0. ``device``: where to run (default: the model's; the model is moved there). ``amp``: bfloat16
    autocast on CUDA.
    """
    frames = np.asarray(frames)
    if frames.ndim != 4 or frames.shape[-1] != 3 or frames.dtype != np.uint8:
        raise InputError(f"frames must be [T, H, W, 3] uint8, got {frames.shape} {frames.dtype}")
    T, H, W = frames.shape[:3]
    q = int(query_frame)
    if not 0 <= q < T:
        raise InputError(f"query_frame {q} outside 0..{T - 1}")
    if int(stride) < 1 or int(chunk) < 1 or int(iters) < 1:
        raise InputError(f"stride, chunk and iters must be >= 1, got {stride}, {chunk}, {iters}")
    if not isinstance(model, CoTracker3Offline | CoTracker3Online):
        raise InputError(f"model must be a CoTracker3 network (load_cotracker3), got {type(model).__name__}")
    stride, chunk, iters = int(stride), int(chunk), int(iters)
    param = next(model.parameters())
    dev = torch.device(device) if device is not None else param.device
    model = model.to(dev).eval()
    model_hw = tuple(model.model_resolution)

    # 1. Queries: the grid in model coordinates
    p0 = grid_points(H, W, stride)
    N = p0.shape[0]
    if N == 0:
        return SparseGridTracks(p0, np.zeros((T, 0, 2), np.float32), np.zeros((T, 0), bool), q)
    xy_m = torch.from_numpy(to_model_xy(p0, (H, W), model_hw)).to(dev, param.dtype)  # [N, 2]

    use_amp = bool(amp) and dev.type == "cuda"
    with torch.inference_mode(), torch.autocast("cuda", dtype=torch.bfloat16, enabled=use_amp):
        # 2. Resize and encode the video once
        video = resize_video(frames, model_hw, dev).to(param.dtype)  # float32 unless the model is float64
        pyramid = model.encode(video)
        logger.debug("CoTracker3 on %d frames, %d queries in chunks of <= %d", T, N, chunk)
        # 3. Track
        if isinstance(model, CoTracker3Offline):
            queries = torch.cat([xy_m.new_full((N, 1), q), xy_m], dim=1)
            xy, score = _track_chunked(model, pyramid, queries, iters, chunk)
        else:
            queries = torch.cat([xy_m.new_zeros(N, 1), xy_m], dim=1)
            xy = np.zeros((T, N, 2), np.float32)
            score = np.zeros((T, N), np.float32)
            xy[q:], score[q:] = _track_chunked(model, [f[:, q:] for f in pyramid], queries, iters, chunk)
            if q > 0:
                back = [f[:, : q + 1].flip(1) for f in pyramid]
                xb, sb = _track_chunked(model, back, queries, iters, chunk)
                xy[:q], score[:q] = xb[:0:-1], sb[:0:-1]
        del pyramid, video

    # 4. Back to our pixel-centre convention; liveness
    xy = from_model_xy(xy, (H, W), model_hw).astype(np.float32)
    inside = (xy[..., 0] >= 0) & (xy[..., 0] < W) & (xy[..., 1] >= 0) & (xy[..., 1] < H)
    alive = (score > threshold) & inside & np.isfinite(xy).all(-1)
    xy[q], alive[q] = p0, True
    return SparseGridTracks(query_xy=p0, xy=xy, alive=alive, query_frame=q)
