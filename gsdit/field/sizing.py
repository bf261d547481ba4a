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

The renderer (:func:`gsdit.field.render.render_field`) also normalises colour by coverage where the
coverage is at least ``NORMALISE_FROM`` (see there), so the slight coverage dips between Gaussians of a
magnified surface do not darken it into a lattice.
"""

from __future__ import annotations

import numpy as np

from gsdit.render.constants import NEAR_PLANE

__all__ = ["SIZINGS", "SHARP_PX", "KAPPA", "RENDER_EPS2D", "NORMALISE_FROM", "adaptive_scales"]

SIZINGS = ("adaptive", "fixed")
KAPPA = 0.4  # total screen standard deviation per output pixel of spacing between neighbours
SHARP_PX = 0.1  # floor of the Gaussian's own screen standard deviation (px), before the dilation
RENDER_EPS2D = 0.1  # px²: the dilation adaptive sizing draws with (3DGS: 0.3)
NORMALISE_FROM = 0.5  # coverage above which colour is divided by coverage


def adaptive_scales(
    footprint: np.ndarray,  # [M] metres per source pixel
    z_out: np.ndarray,  # [M] depth in the output camera
    f_out: float,  # output focal length (px)
    kappa: float = KAPPA,
    eps2d: float = RENDER_EPS2D,
    sharp_px: float = SHARP_PX,
) -> np.ndarray:  # [M] float32 world standard deviations
    """World standard deviations that draw each Gaussian at the size of the module docstring."""
    z = np.maximum(np.asarray(z_out, np.float32), np.float32(NEAR_PLANE))
    m = np.maximum(np.asarray(footprint, np.float32) * np.float32(f_out) / z, np.float32(1.0))
    s2 = np.maximum(np.float32(sharp_px) ** 2, (np.float32(kappa) * m) ** 2 - np.float32(eps2d))
    return (np.sqrt(s2) * z / np.float32(f_out)).astype(np.float32)
