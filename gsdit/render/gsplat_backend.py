"""The CUDA backend: gsplat's tile intersection and rasterization kernels fed with our own projection.

gsplat (nerfstudio-project/gsplat, ``pip install gsplat``) is imported lazily, only when this backend
runs. Rather than ``gsplat.rasterization()``, whose projection differs from the contract in small ways
(its per-axis, opacity-aware radii since 1.5 — a tighter box than the 3σ square, so it reaches other
tiles — and its Jacobian clamped to 1.3× the field of view), we compute the projection with the torch
twin (:func:`gsdit.render.reference.project`, on the GPU, vectorised) and hand the 3σ radii, means,
conics and depths to gsplat's public low-level kernels:

1. ``isect_tiles`` lists the tiles of each footprint (same rule: floor/ceil of (u ± r)/16) and sorts the
   (tile, depth) keys with a stable radix sort, so ties keep the input order as in the other backends;
2. ``isect_offset_encode`` turns the sorted keys into per-tile ranges;
3. ``rasterize_to_pixels`` composites front to back with the 3DGS rules. The extra channels carry z and 1,
   so that channel 3 / channel 4 = Σ w z / Σ w is the normalised expected depth.

Residual differences from the contract (all at the level of float32 rounding or of rare inputs):
``rasterize_to_pixels`` clamps α at 0.999, so opacities are clamped to 0.99 first; for o <= 0.99 this
gives exactly α = min(0.99, o·G), but for o > 0.99 it gives 0.99·G where the contract has min(0.99, o·G)
(equal at the centre, at most 1% of α lower elsewhere). It stops when T' <= 1e-4 rather than < 1e-4 and
uses ``__expf``; pixels whose decision sits exactly on a threshold can therefore differ.
"""

from __future__ import annotations

import torch

from gsdit.render.constants import ALPHA_MAX, EPS2D, TILE_SIZE
from gsdit.render.reference import project

__all__ = ["rasterize_gsplat"]


def _radii_have_two_axes(gsplat_module) -> bool:
    """gsplat >= 1.5 takes per-axis radii [..., N, 2]; 1.4 takes one radius per Gaussian [..., N]."""
    parts = gsplat_module.__version__.split(".")
    major, minor = int(parts[0]), int("".join(ch for ch in parts[1] if ch.isdigit()) or 0)
    return (major, minor) >= (1, 5)


def rasterize_gsplat(
    means: torch.Tensor,  # [N, 3] float32 on a CUDA device
    colors: torch.Tensor,  # [N, 3]
    opacities: torch.Tensor,  # [N]
    scales: torch.Tensor,  # [N] or [N, 3]
    K: torch.Tensor,  # [3, 3]
    width: int,
    height: int,
    background: torch.Tensor,  # [3]
    eps2d: float = EPS2D,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Render with gsplat's CUDA kernels; returns rgb [H, W, 3], alpha [H, W], depth [H, W] (float32)."""
    import gsplat

    device, f32 = means.device, torch.float32
    n_tx, n_ty = -(-width // TILE_SIZE), -(-height // TILE_SIZE)

    # 1. Projection, 3σ radii and culling, exactly as the twin.
    p = project(means, scales, opacities, colors, K, width, height, eps2d)
    valid = p.valid
    if not bool(valid.any()):  # nothing to draw (also keeps empty launches away from the kernels)
        bg = background.to(device=device, dtype=f32)
        zeros = torch.zeros(height, width, device=device, dtype=f32)
        return bg.expand(height, width, 3).clone(), zeros, zeros.clone()
    means2d = torch.where(valid[:, None], p.uv, 0.0).to(f32).contiguous()
    conics = torch.where(valid[:, None], p.conic, 0.0).to(f32).contiguous()
    depths = torch.where(valid, p.z, 1.0).to(f32).contiguous()
    # radius 0 makes gsplat skip a Gaussian; 2^30 keeps int32 safe and still covers any image.
    radius = torch.where(valid, p.radius.clamp(max=2.0**30), 0.0).to(torch.int32)
    radii = torch.stack([radius, radius], dim=-1) if _radii_have_two_axes(gsplat) else radius

    # 2. Tile lists sorted by (tile, depth), then per-tile ranges.
    _, isect_ids, flatten_ids = gsplat.isect_tiles(
        means2d[None], radii[None].contiguous(), depths[None], TILE_SIZE, n_tx, n_ty
    )
    isect_offsets = gsplat.isect_offset_encode(isect_ids, 1, n_tx, n_ty)

    # 3. Front-to-back compositing of [r, g, b, z, 1].
    ones = torch.ones_like(depths)
    feats = torch.cat([colors.to(f32), depths[:, None], ones[:, None]], dim=-1).contiguous()
    opac = torch.where(valid, opacities.to(f32).clamp(max=ALPHA_MAX), 0.0).contiguous()
    bg = torch.cat([background.to(device=device, dtype=f32), torch.zeros(2, device=device, dtype=f32)])
    render, render_alpha = gsplat.rasterize_to_pixels(
        means2d[None], conics[None], feats[None], opac[None], width, height, TILE_SIZE,
        isect_offsets, flatten_ids, backgrounds=bg[None],
    )  # fmt: skip
    render, alpha = render[0], render_alpha[0, ..., 0]
    w_sum = render[..., 4]
    depth = torch.where(w_sum > 0, render[..., 3] / w_sum.clamp(min=1e-30), 0.0)
    return render[..., :3].contiguous(), alpha.contiguous(), depth
