"""The readable PyTorch twin of the rasterizer: the semantics of :mod:`gsdit.render.rasterize`, plainly.

Every step is a dense tensor expression, so the fast backends can be held to it (STYLE.md item 1). It
computes in the dtype of ``means`` (float32 or float64), on its device. Pixels are processed one 16×16
tile at a time with a dense [pixels, Gaussians-of-the-tile] evaluation; that is the only concession to
speed, and it is exact because a Gaussian reaches precisely the tiles its footprint selects.
"""

from __future__ import annotations

from typing import NamedTuple

import torch

from gsdit.render.constants import ALPHA_MAX, ALPHA_MIN, EPS2D, NEAR_PLANE, SIGMA_EXTENT, T_MIN, TILE_SIZE

__all__ = ["Projection", "project", "rasterize_reference"]


class Projection(NamedTuple):
    uv: torch.Tensor  # [N, 2] projected means u = fx·x/z + cx, v = fy·y/z + cy
    conic: torch.Tensor  # [N, 3] (a, b, c) of Σ2D⁻¹ = [[a, b], [b, c]]
    z: torch.Tensor  # [N] camera depth
    radius: torch.Tensor  # [N] ceil(3·sqrt(λmax(Σ2D))) pixels
    tiles: torch.Tensor  # [N, 4] int64 tile range tx0, tx1, ty0, ty1 (ends exclusive)
    valid: torch.Tensor  # [N] bool: survives culling


def _ewa(
    x: torch.Tensor,  # [N] camera-space mean
    y: torch.Tensor,
    zs: torch.Tensor,  # [N] depth (> NEAR_PLANE)
    var: torch.Tensor,  # [N, 3] diag(Σ3D)
    K: torch.Tensor,  # [3, 3] in the dtype of x
    eps2d: float = EPS2D,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:  # uv [N, 2], conic [N, 3], radius [N]
    """Projected mean, Σ2D⁻¹ and the 3σ radius, in the dtype of the inputs."""
    fx, fy, cx, cy = K[0, 0], K[1, 1], K[0, 2], K[1, 2]
    # Σ2D = J Σ3D Jᵀ + eps2d·I,  J = [[fx/z, 0, −fx·x/z²], [0, fy/z, −fy·y/z²]]
    j00, j02 = fx / zs, -fx * x / zs**2
    j11, j12 = fy / zs, -fy * y / zs**2
    sxx = j00**2 * var[:, 0] + j02**2 * var[:, 2]
    sxy = j02 * j12 * var[:, 2]
    syy = j11**2 * var[:, 1] + j12**2 * var[:, 2]
    # det(J Σ3D Jᵀ) by Cauchy–Binet (a sum of squares, so no cancellation), then the dilation.
    det = var[:, 0] * var[:, 1] * (j00 * j11) ** 2 + var[:, 2] * (
        var[:, 0] * (j00 * j12) ** 2 + var[:, 1] * (j02 * j11) ** 2
    )
    det = det + eps2d * (sxx + syy) + eps2d**2
    sxx, syy = sxx + eps2d, syy + eps2d
    conic = torch.stack([syy / det, -sxy / det, sxx / det], dim=-1)
    lam_max = 0.5 * (sxx + syy) + torch.sqrt((0.5 * (sxx - syy)) ** 2 + sxy**2)
    radius = torch.ceil(SIGMA_EXTENT * torch.sqrt(lam_max))
    uv = torch.stack([fx * x / zs + cx, fy * y / zs + cy], dim=-1)
    return uv, conic, radius


def project(
    means: torch.Tensor,  # [N, 3] camera-space centres
    scales: torch.Tensor,  # [N] or [N, 3] standard deviations
    opacities: torch.Tensor,  # [N]
    colors: torch.Tensor,  # [N, 3] (only checked for finiteness)
    K: torch.Tensor,  # [3, 3]
    width: int,
    height: int,
    eps2d: float = EPS2D,
) -> Projection:
    """EWA projection (Zwicker et al. 2002; 3DGS Eq. 5) of axis-aligned Gaussians, footprint and culling.

    Computed in the dtype of ``means``; the Gaussians whose float32 projection overflows (huge scales,
    means far off-axis close to the near plane) are projected again in float64 and rounded, as the cpu
    kernel projects everything, so both backends draw or drop them alike.
    """
    x, y, z = means.unbind(-1)
    var = (scales[:, None] if scales.ndim == 1 else scales).expand(-1, 3) ** 2  # diag(Σ3D)
    zs = torch.where(z > NEAR_PLANE, z, torch.ones_like(z))  # placeholder depth for culled points
    uv, conic, radius = _ewa(x, y, zs, var, K.to(means.dtype), eps2d)
    r_ok = torch.isfinite(radius)
    over = ~(torch.isfinite(torch.cat([var, uv, conic], -1)).all(-1) & r_ok)
    if means.dtype != torch.float64 and bool(over.any()):
        s64 = (scales[:, None] if scales.ndim == 1 else scales)[over].to(torch.float64)
        p64 = (v[over].to(torch.float64) for v in (x, y, zs))
        uv64, conic64, r64 = _ewa(*p64, s64.expand(-1, 3) ** 2, K.to(torch.float64), eps2d)
        uv[over], conic[over], radius[over] = uv64.to(uv.dtype), conic64.to(uv.dtype), r64.to(uv.dtype)
        r_ok[over] = torch.isfinite(r64)

    # Tiles that the square footprint [u−r, u+r]×[v−r, v+r] overlaps (gsplat's isect_tiles rule).
    n_tiles = torch.tensor([-(-width // TILE_SIZE), -(-height // TILE_SIZE)], device=means.device)
    lo = torch.floor(uv / TILE_SIZE - radius[:, None] / TILE_SIZE)
    hi = torch.ceil(uv / TILE_SIZE + radius[:, None] / TILE_SIZE)
    lo = torch.minimum(lo.clamp(min=0), n_tiles).nan_to_num(0).long()
    hi = torch.minimum(hi.clamp(min=0), n_tiles).nan_to_num(0).long()
    tiles = torch.stack([lo[:, 0], hi[:, 0], lo[:, 1], hi[:, 1]], dim=-1)

    finite = torch.cat([means, uv, conic, opacities[:, None], colors], -1)
    valid = (z > NEAR_PLANE) & torch.isfinite(finite).all(-1) & r_ok & (hi > lo).all(-1)
    return Projection(uv, conic, z, radius, tiles, valid)


def rasterize_reference(
    means: torch.Tensor,  # [N, 3]
    colors: torch.Tensor,  # [N, 3]
    opacities: torch.Tensor,  # [N]
    scales: torch.Tensor,  # [N] or [N, 3]
    K: torch.Tensor,  # [3, 3]
    width: int,
    height: int,
    background: torch.Tensor | None = None,  # [3]
    eps2d: float = EPS2D,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Render front to back, tile by tile; returns rgb [H, W, 3], alpha [H, W], depth [H, W]."""
    H, W, dtype, device = height, width, means.dtype, means.device
    bg = torch.zeros(3, dtype=dtype, device=device) if background is None else background
    p = project(means, scales, opacities, colors, K, W, H, eps2d)
    ids = torch.nonzero(p.valid).squeeze(1)
    ids = ids[torch.argsort(p.z[ids], stable=True)]  # front to back; ties keep the input order

    rgb = bg.expand(H, W, 3).clone()
    alpha = torch.zeros(H, W, dtype=dtype, device=device)
    depth = torch.zeros(H, W, dtype=dtype, device=device)
    for ty in range(-(-H // TILE_SIZE)):
        row = ids[(p.tiles[ids, 2] <= ty) & (ty < p.tiles[ids, 3])]
        y0, y1 = ty * TILE_SIZE, min((ty + 1) * TILE_SIZE, H)
        for tx in range(-(-W // TILE_SIZE)):
            g = row[(p.tiles[row, 0] <= tx) & (tx < p.tiles[row, 1])]  # this tile's Gaussians, in order
            if len(g) == 0:
                continue
            x0, x1 = tx * TILE_SIZE, min((tx + 1) * TILE_SIZE, W)
            # Pixel centres (j + 0.5, i + 0.5) against every Gaussian of the tile: [P, M].
            py, px = torch.meshgrid(
                torch.arange(y0, y1, dtype=dtype, device=device) + 0.5,
                torch.arange(x0, x1, dtype=dtype, device=device) + 0.5,
                indexing="ij",
            )
            dx = px.reshape(-1, 1) - p.uv[g, 0]
            dy = py.reshape(-1, 1) - p.uv[g, 1]
            a, b, c = p.conic[g].unbind(-1)
            power = 0.5 * (a * dx * dx + c * dy * dy) + b * dx * dy  # ½ dᵀ Σ2D⁻¹ d
            alpha_ = (opacities[g] * torch.exp(-power)).clamp(max=ALPHA_MAX)
            alpha_ = torch.where(alpha_ < ALPHA_MIN, 0.0, alpha_)  # skipped fragments change nothing
            # Front-to-back compositing with the 3DGS early stop: a fragment is kept while the
            # transmittance after it stays >= T_MIN; T_after never increases, so the kept set is a prefix.
            T_after = torch.cumprod(1.0 - alpha_, dim=1)
            kept = T_after >= T_MIN
            T_before = torch.cat([torch.ones_like(T_after[:, :1]), T_after[:, :-1]], dim=1)
            w = torch.where(kept, alpha_ * T_before, 0.0)  # w_i = α_i · T_i
            T_final = torch.where(kept, T_after, 1.0).amin(dim=1)  # T after the last kept fragment
            w_sum = w.sum(dim=1)
            z_mean = torch.where(w_sum > 0, (w @ p.z[g]) / w_sum.clamp(min=torch.finfo(dtype).tiny), 0.0)
            rgb[y0:y1, x0:x1] = (w @ colors[g] + T_final[:, None] * bg).reshape(y1 - y0, x1 - x0, 3)
            alpha[y0:y1, x0:x1] = (1.0 - T_final).reshape(y1 - y0, x1 - x0)
            depth[y0:y1, x0:x1] = z_mean.reshape(y1 - y0, x1 - x0)
    return rgb, alpha, depth
