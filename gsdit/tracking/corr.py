"""All-pairs correlation pyramid and its windowed lookup (RAFT §3.2).

C(p, q) = ⟨f_ref(p), f_tgt(q)⟩ / √D for every reference pixel p and target pixel q at 1/8 resolution;
level l average-pools C over the target dimensions by 2^l. A lookup at the current position x(p) (1/8
pixel units) reads every level bilinearly on the (2r+1)² window x(p)/2^l + δ, δ ∈ {−r..r}², zero outside
the image. Because pooling is linear, level l equals the correlation with the 2^l-pooled target features —
:func:`corr_lookup_reference` computes the lookup that way, as an independent check.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F

__all__ = ["CorrPyramid", "corr_lookup_reference", "bilinear_sample"]


def bilinear_sample(
    img: torch.Tensor,  # [B, C, H, W]
    xy: torch.Tensor,  # [B, ..., 2] positions in pixel units of img, integer = pixel centre
) -> torch.Tensor:  # [B, C, ...]
    """Bilinear sampling with zero padding; (0, 0) is the centre of the top-left pixel."""
    B, C, H, W = img.shape
    shape = xy.shape[1:-1]
    g = xy.reshape(B, -1, 1, 2)
    gx = 2 * g[..., 0] / max(W - 1, 1) - 1
    gy = 2 * g[..., 1] / max(H - 1, 1) - 1
    out = F.grid_sample(
        img, torch.stack([gx, gy], -1), mode="bilinear", padding_mode="zeros", align_corners=True
    )
    return out.reshape(B, C, *shape)


def _window(radius: int, device, dtype) -> torch.Tensor:  # [(2r+1)², 2] (dx, dy), dy major
    d = torch.arange(-radius, radius + 1, device=device, dtype=dtype)
    dy, dx = torch.meshgrid(d, d, indexing="ij")
    return torch.stack([dx, dy], -1).reshape(-1, 2)


class CorrPyramid:
    """Correlation of a reference and a target feature map, pooled into ``levels`` levels."""

    def __init__(self, f_ref: torch.Tensor, f_tgt: torch.Tensor, levels: int = 4, radius: int = 3) -> None:
        B, D, h, w = f_ref.shape
        self.levels, self.radius = levels, radius
        corr = torch.einsum("bdp,bdq->bpq", f_ref.flatten(2), f_tgt.flatten(2)) / D**0.5
        corr = corr.reshape(B * h * w, 1, h, w)
        self.pyramid = [corr]
        for _ in range(levels - 1):
            corr = F.avg_pool2d(corr, 2, stride=2)
            self.pyramid.append(corr)
        self.B, self.h, self.w = B, h, w

    @property
    def channels(self) -> int:
        return self.levels * (2 * self.radius + 1) ** 2

    def __call__(self, coords: torch.Tensor) -> torch.Tensor:  # coords [B, 2, h, w] → [B, L·(2r+1)², h, w]
        B, _, h, w = coords.shape
        win = _window(self.radius, coords.device, coords.dtype)  # [K, 2]
        c = coords.permute(0, 2, 3, 1).reshape(B * h * w, 1, 1, 2)
        out = []
        for lvl, corr in enumerate(self.pyramid):
            pts = c / 2**lvl + win.view(1, 1, -1, 2)  # [BHW, 1, K, 2]
            s = bilinear_sample(corr, pts.reshape(B * h * w, -1, 2))  # [BHW, 1, K]
            out.append(s.reshape(B, h, w, -1))
        return torch.cat(out, -1).permute(0, 3, 1, 2).contiguous()


def corr_lookup_reference(
    f_ref: torch.Tensor,  # [B, D, h, w]
    f_tgt: torch.Tensor,  # [B, D, h, w]
    coords: torch.Tensor,  # [B, 2, h, w]
    levels: int = 4,
    radius: int = 3,
) -> torch.Tensor:  # [B, L·(2r+1)², h, w]
    """The pyramid lookup computed from pooled target features, one reference pixel at a time (slow)."""
    B, D, h, w = f_ref.shape
    win = _window(radius, coords.device, coords.dtype)
    out = torch.zeros(B, levels * win.shape[0], h, w, dtype=f_ref.dtype)
    feats = [f_tgt]
    for _ in range(levels - 1):
        feats.append(F.avg_pool2d(feats[-1], 2, stride=2))
    for b in range(B):
        for i in range(h):
            for j in range(w):
                for lvl, ft in enumerate(feats):
                    pts = coords[b, :, i, j] / 2**lvl + win  # [K, 2]
                    samp = bilinear_sample(ft[b : b + 1], pts[None])[0]  # [D, K]
                    k0 = lvl * win.shape[0]
                    out[b, k0 : k0 + win.shape[0], i, j] = f_ref[b, :, i, j] @ samp / D**0.5
    return out
