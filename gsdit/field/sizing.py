"""Sizing the Gaussians of a pseudo 4D field for the camera they are drawn in (``sizing="adaptive"``).

One Gaussian per source pixel must do two things that a fixed size cannot do at once: reproduce the input
sharply at the source camera, and close the surface when a new camera magnifies it (zoom, dolly zoom, a
camera that moves closer). Both depend on one number per Gaussian and camera, the *magnification*

    m = footprint · f_out / z_out        output pixels per source pixel

(``footprint`` the world size of one source pixel where the Gaussian was lifted, ``f_out`` the output
camera's focal length, ``z_out`` the Gaussian's depth in it). Neighbouring Gaussians are m output pixels
apart. The rasterizer draws a Gaussian of screen standard deviation s with a screen-space dilation ε
(``eps2d``; 3DGS uses 0.3 px², adaptive sizing draws with ``RENDER_EPS2D`` = 0.1 px²), i.e. with a total
standard deviation sqrt(s² + ε). Adaptive sizing asks for a total of ``KAPPA`` · max(m, 1):

    s = sqrt(max(SHARP_PX², (KAPPA · max(m, 1))² − ε)),    world σ = s · z_out / f_out

At the source camera (m = 1) the total is 0.4 px: a pixel's own Gaussian dominates it (a neighbour 1 px
away weighs e^(−1/0.32) ≈ 4 %), so the input comes back nearly exactly, while a point between four
Gaussians still gets coverage 1 − (1 − e^(−0.5/0.32))⁴ ≈ 0.61, so a slightly moved camera sees a closed
surface. Under magnification the total grows with m (zoom 1.5: 0.6 px), so the zoomed surface stays
closed; below m = 1 it stays at 0.4 px (the anti-aliasing floor). 3DGS's 0.3 px² dilation alone would
be 0.55 px: it blurs the source view to ~30 dB.

Measured on DAVIS camel and blackswan (288×512, mask-layered depth, frames 0/12/24) and two held-out
synthetic scenes (256², frames 0/12/23): source camera / worst zoom-1.5 frame against the magnified input /
arcball:left:30 coverage —
KAPPA 0.36: 52.2 / 32.9 / 0.689 dB (camel), 49.5 / 31.8 / 0.768 (synth 0);
KAPPA 0.40: 46.0 / 34.0 / 0.713 (camel), 49.2 / 37.8 / 0.744 (blackswan), 43.1 / 32.1 / 0.786 (synth 0);
KAPPA 0.45: 39.8 / 33.7 / 0.715 (camel), 36.8 / 31.7 / 0.788 (synth 0);
the former fixed 0.6 px sizes with the 0.3 px² dilation: 23.8 / 24.6 dB on camel.
``benchmarks/fields.py`` measures the chosen values on every clip.

A surface the source camera sees obliquely and the new camera faces spreads its Gaussians further apart in
one direction than the isotropic m says; :func:`grid_stretch` measures, per Gaussian, how far its
source-grid neighbours on the same surface land in the new view, and m is the larger of the two, the
stretch capped at ``MAX_STRETCH`` (2) times the isotropic m — the jitter of estimated tracks would
otherwise read as stretch and bloat every Gaussian, 1.43× the render time of fixed sizes on D3D-PT tracks
of DAVIS camel (synthetic
arcball:30, seeds 0 and 1: coverage 0.786 → 0.790 and 0.767 → 0.776; the former fixed sizes cover 1 %
more, by smearing depth edges into the holes, at 6 dB less PSNR over covered pixels).

The renderer (:func:`gsdit.field.render.render_field`) also normalises colour by coverage where the
coverage is at least ``NORMALISE_FROM`` (see there), so the slight coverage dips between Gaussians of a
magnified surface do not darken it into a lattice.
"""

from __future__ import annotations

import numba
import numpy as np

from gsdit.camera.intrinsics import project
from gsdit.render.constants import NEAR_PLANE

__all__ = [
    "SIZINGS",
    "SHARP_PX",
    "KAPPA",
    "RENDER_EPS2D",
    "NORMALISE_FROM",
    "adaptive_scales",
    "grid_stretch",
]

SIZINGS = ("adaptive", "fixed")
KAPPA = 0.4  # total screen standard deviation per output pixel of spacing between neighbours
SHARP_PX = 0.1  # floor of the Gaussian's own screen standard deviation (px), before the dilation
RENDER_EPS2D = 0.1  # px²: the dilation adaptive sizing draws with (3DGS: 0.3)
NORMALISE_FROM = 0.5  # coverage above which colour is divided by coverage


MAX_STRETCH = 2.0  # the grid stretch may at most double the isotropic magnification
SAME_SURFACE = 0.1  # neighbours whose source footprints differ by more than this (relative) are an edge


def grid_stretch(
    means: np.ndarray,  # [M, 3] in the output camera
    K: np.ndarray,  # [3, 3] output intrinsics
    footprint: np.ndarray,  # [M] source footprints (their ratio tells a depth edge)
    index: np.ndarray | None,  # [M] Gaussian ids (None: 0..M-1)
    num_gaussians: int,
    image_size: tuple[int, int],
) -> np.ndarray | None:  # [M] float32 output pixels between a Gaussian and its farthest grid neighbour
    """How far apart, in output pixels, each Gaussian and its source-grid neighbours (the pixels left,
    right, above and below it in its reference frame) land — the local stretch of the surface in the new
    view, which the isotropic magnification misses where a surface seen obliquely from the source camera
    faces the new one. Neighbours across a depth edge (footprints differing by more than
    ``SAME_SURFACE``) or not drawn do not count. None when the field is not whole grids of
    ``image_size`` (then only the isotropic magnification is used)."""
    H, W = image_size
    if num_gaussians % (H * W) or H < 2 or W < 2:
        return None
    idx = np.arange(len(means)) if index is None else np.asarray(index)
    xy, ok = project(means, K, NEAR_PLANE)
    fp = np.asarray(footprint, np.float32)
    return _stretch(xy.astype(np.float32), ok, fp, idx.astype(np.int64), num_gaussians // (H * W), H, W)


@numba.njit(cache=True)
def _stretch(xy, ok, footprint, idx, R, H, W):  # noqa: N803
    """grid_stretch's grid pass: scatter the drawn Gaussians into their reference grids, then for every
    pair of horizontal and vertical grid neighbours on the same surface raise both ends' stretch to their
    distance (float32 throughout, as the formula in :func:`grid_stretch`)."""
    nan = np.float32(np.nan)
    u = np.full((R, H, W), nan, np.float32)
    v = np.full((R, H, W), nan, np.float32)
    fp = np.full((R, H, W), nan, np.float32)
    for i in range(idx.shape[0]):
        g = idx[i]
        r, rest = g // (H * W), g % (H * W)
        y, x = rest // W, rest % W
        if ok[i]:
            u[r, y, x], v[r, y, x] = xy[i, 0], xy[i, 1]
        fp[r, y, x] = footprint[i]
    out = np.zeros((R, H, W), np.float32)
    same = np.float32(SAME_SURFACE)
    for r in range(R):
        for y in range(H):
            for x in range(W):
                for dy, dx in ((0, 1), (1, 0)):
                    y2, x2 = y + dy, x + dx
                    if y2 >= H or x2 >= W:
                        continue
                    fa, fb = fp[r, y, x], fp[r, y2, x2]
                    if not abs(fb - fa) <= same * min(fa, fb):
                        continue  # an edge, or a neighbour that is not drawn (NaN)
                    du, dv = u[r, y2, x2] - u[r, y, x], v[r, y2, x2] - v[r, y, x]
                    d = np.sqrt(du * du + dv * dv)
                    if not np.isfinite(d):
                        continue
                    out[r, y, x] = max(out[r, y, x], d)
                    out[r, y2, x2] = max(out[r, y2, x2], d)
    res = np.empty(idx.shape[0], np.float32)
    for i in range(idx.shape[0]):
        g = idx[i]
        r, rest = g // (H * W), g % (H * W)
        res[i] = out[r, rest // W, rest % W]
    return res


def adaptive_scales(
    footprint: np.ndarray,  # [M] metres per source pixel
    z_out: np.ndarray,  # [M] depth in the output camera
    f_out: float,  # output focal length (px)
    kappa: float = KAPPA,
    eps2d: float = RENDER_EPS2D,
    sharp_px: float = SHARP_PX,
    stretch: np.ndarray | None = None,  # [M] grid_stretch (output px to the farthest neighbour)
) -> np.ndarray:  # [M] float32 world standard deviations
    """World standard deviations that draw each Gaussian at the size of the module docstring."""
    z = np.maximum(np.asarray(z_out, np.float32), np.float32(NEAR_PLANE))
    m = np.maximum(np.asarray(footprint, np.float32) * np.float32(f_out) / z, np.float32(1.0))
    if stretch is not None:  # at most MAX_STRETCH × the isotropic one: noisy tracks must not bloat
        m = np.maximum(m, np.minimum(stretch, np.float32(MAX_STRETCH) * m))
    s2 = np.maximum(np.float32(sharp_px) ** 2, (np.float32(kappa) * m) ** 2 - np.float32(eps2d))
    return (np.sqrt(s2) * z / np.float32(f_out)).astype(np.float32)
