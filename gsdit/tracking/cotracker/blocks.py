"""CoTracker3's building blocks: network sizes, small encodings, the feature CNN, the update transformer.

Module and parameter names follow the official state dicts (see :mod:`gsdit.tracking.cotracker`); the
networks that assemble these blocks are in :mod:`gsdit.tracking.cotracker.models`.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn.functional as F
from torch import Tensor, nn

__all__ = [
    "CoTracker3Config",
    "POSENC_DIM",
    "posenc",
    "sincos_1d",
    "neighbourhood_offsets",
    "sample_features",
    "FeatureEncoder",
    "Mlp",
    "UpdateFormer",
]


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
        return 2 + self.corr_levels * self.corr_dim + POSENC_DIM


# ----------------------------------------------------------------------------------------------------
# Small helpers
# ----------------------------------------------------------------------------------------------------

POSENC_DEGREES = 10  # Fourier features sin(2^k u), cos(2^k u), k = 0..9, of the 4 displacement numbers
POSENC_DIM = 4 + 4 * 2 * POSENC_DEGREES


def posenc(u: Tensor) -> Tensor:  # [..., D] -> [..., D + 2·10·D]
    """[u, sin(2^k u), cos(2^k u)] with the scale outermost (the order the checkpoints expect)."""
    scales = 2.0 ** torch.arange(POSENC_DEGREES, dtype=u.dtype, device=u.device)
    ub = (u[..., None, :] * scales[:, None]).flatten(-2)  # [..., 10·D]
    return torch.cat([u, torch.sin(ub), torch.cos(ub)], dim=-1)


def sincos_1d(dim: int, n: int) -> Tensor:  # [1, n, dim]
    """Sine–cosine embedding of the positions p = 0..n-1: [sin(p ω_k), cos(p ω_k)], ω_k = 10⁴^(−2k/dim)."""
    omega = 1.0 / 10000 ** (torch.arange(dim // 2, dtype=torch.float64) / (dim / 2.0))
    angle = torch.arange(n, dtype=torch.float64)[:, None] * omega
    return torch.cat([torch.sin(angle), torch.cos(angle)], dim=1)[None].float()


def neighbourhood_offsets(r: int, device: torch.device) -> Tensor:  # [(2r+1)², 2]
    """(dx, dy) of a (2r+1)×(2r+1) neighbourhood, dx outermost (this order fixes corr_mlp's inputs)."""
    d = torch.arange(-r, r + 1, dtype=torch.float32, device=device)
    dx, dy = torch.meshgrid(d, d, indexing="ij")
    return torch.stack([dx, dy], dim=-1).reshape(-1, 2)


def sample_features(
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


class ResidualBlock(nn.Module):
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


class FeatureEncoder(nn.Module):
    """Multi-scale CNN: features at 1/2, 1/4, 1/8, 1/16 resized to 1/stride, concatenated and fused."""

    def __init__(self, dim: int, stride: int) -> None:
        super().__init__()
        self.stride = stride
        widths = (dim // 2, dim // 4 * 3, dim, dim)
        self.conv1 = nn.Conv2d(3, widths[0], 7, stride=2, padding=3)
        c = widths[0]
        for i, (w, s) in enumerate(zip(widths, (1, 2, 2, 2), strict=True)):
            setattr(self, f"layer{i + 1}", nn.Sequential(ResidualBlock(c, w, s), ResidualBlock(w, w, 1)))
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


class Mlp(nn.Module):
    def __init__(self, c_in: int, c_hidden: int, c_out: int, tanh_gelu: bool) -> None:
        super().__init__()
        self.fc1 = nn.Linear(c_in, c_hidden)
        self.fc2 = nn.Linear(c_hidden, c_out)
        self.act = nn.GELU(approximate="tanh" if tanh_gelu else "none")

    def forward(self, x: Tensor) -> Tensor:
        return self.fc2(self.act(self.fc1(x)))


class Attention(nn.Module):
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


class SelfAttnBlock(nn.Module):
    """Pre-norm transformer block: x + Attn(LN x), then x + MLP(LN x)."""

    def __init__(self, dim: int, heads: int, head_dim: int, mlp_ratio: float) -> None:
        super().__init__()
        self.norm1 = nn.LayerNorm(dim, elementwise_affine=False, eps=1e-6)
        self.attn = Attention(dim, heads, head_dim)
        self.norm2 = nn.LayerNorm(dim, elementwise_affine=False, eps=1e-6)
        self.mlp = Mlp(dim, int(dim * mlp_ratio), dim, tanh_gelu=True)

    def forward(self, x: Tensor) -> Tensor:
        x = x + self.attn(self.norm1(x))
        return x + self.mlp(self.norm2(x))


class CrossAttnBlock(nn.Module):
    """x + Attn(LN x, LN' context), then x + MLP(LN x)."""

    def __init__(self, dim: int, heads: int, head_dim: int, mlp_ratio: float) -> None:
        super().__init__()
        self.norm1 = nn.LayerNorm(dim, elementwise_affine=False, eps=1e-6)
        self.norm_context = nn.LayerNorm(dim)
        self.cross_attn = Attention(dim, heads, head_dim)
        self.norm2 = nn.LayerNorm(dim, elementwise_affine=False, eps=1e-6)
        self.mlp = Mlp(dim, int(dim * mlp_ratio), dim, tanh_gelu=True)

    def forward(self, x: Tensor, context: Tensor) -> Tensor:
        x = x + self.cross_attn(self.norm1(x), self.norm_context(context))
        return x + self.mlp(self.norm2(x))


class UpdateFormer(nn.Module):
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
        self.time_blocks = nn.ModuleList(SelfAttnBlock(dim, heads, hd, ratio) for _ in range(cfg.time_depth))
        self.space_every = 0
        if cfg.add_space_attn:
            n = cfg.space_depth
            self.space_every = cfg.time_depth // n
            self.space_virtual_blocks = nn.ModuleList(SelfAttnBlock(dim, heads, hd, ratio) for _ in range(n))
            self.space_point2virtual_blocks = nn.ModuleList(
                CrossAttnBlock(dim, heads, hd, ratio) for _ in range(n)
            )
            self.space_virtual2point_blocks = nn.ModuleList(
                CrossAttnBlock(dim, heads, hd, ratio) for _ in range(n)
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
