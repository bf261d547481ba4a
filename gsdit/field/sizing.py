"""Sizing the Gaussians of a pseudo 4D field for the camera they are drawn in (``sizing="adaptive"``).

One Gaussian per source pixel must do two things that a fixed size cannot do at once: reproduce the input
sharply at the source camera, and close the surface when a new camera magnifies it (zoom, dolly zoom, a
camera that moves closer). Both depend on one number per Gaussian and camera, the *magnification*

    m = footprint · f_out / z_out        output pixels per source pixel

(``footprint`` the world size of one source pixel where the Gaussian was lifted, ``f_out`` the output
camera's focal length, ``z_out`` the Gaussian's depth in it). Neighbouring Gaussians are m output pixels
apart. The rasterizer draws a Gaussian of screen standard deviation s with the 0.3 px² dilation of 3DGS
(``EPS2D``), i.e. with total standard deviation sqrt(s² + 0.3). Adaptive sizing asks for a total of
``KAPPA`` · m (a closed surface: every point between neighbours gets coverage), but never less than the
sharp size ``SHARP_PX``:

    s = sqrt(max(SHARP_PX², (KAPPA · m)² − EPS2D)),    world σ = s · z_out / f_out

At the source camera (m = 1) this is the sharp size: the Gaussians are the input's pixels, barely blurred.
At zoom 1.5 (m = 1.5) a Gaussian grows to 0.51 px screen (0.75 px total), so the zoomed surface stays
closed. The two constants were chosen on DAVIS camel and blackswan at 288×512 with a mask-layered depth
(source camera / zoom-1.5 against the magnified input, frames 0–48): KAPPA 0.6 gives 30.6 / 30.6 dB,
0.55 gives 32.7 / 31.8 dB, 0.5 gives 32.7 / 32.9 dB on camel (35.7 / 36.8 dB on blackswan), while
fixed 0.6 px sizes give 23.8 / 24.6 dB; below 0.5 the coverage between magnified neighbours drops
towards the 0.5 threshold of the mask. ``benchmarks/fields.py`` measures the chosen values.

The renderer (:func:`gsdit.field.render.render_field`) also normalises colour by coverage where the
coverage is at least ``NORMALISE_FROM`` (see there), so the slight coverage dips between Gaussians of a
magnified surface do not darken it into a lattice.
"""

from __future__ import annotations

import numpy as np

from gsdit.render.constants import EPS2D, NEAR_PLANE

__all__ = ["SIZINGS", "SHARP_PX", "KAPPA", "NORMALISE_FROM", "adaptive_scales"]

SIZINGS = ("adaptive", "fixed")
SHARP_PX = 0.1  # screen standard deviation (px) of a Gaussian at magnification 1 (before dilation)
KAPPA = 0.5  # total standard deviation per output pixel of spacing between neighbours
NORMALISE_FROM = 0.5  # coverage above which colour is divided by coverage


def adaptive_scales(
    footprint: np.ndarray,  # [M] metres per source pixel
    z_out: np.ndarray,  # [M] depth in the output camera
    f_out: float,  # output focal length (px)
    sharp_px: float = SHARP_PX,
    kappa: float = KAPPA,
) -> np.ndarray:  # [M] float32 world standard deviations
    """World standard deviations that draw each Gaussian at the size of the module docstring."""
    z = np.maximum(np.asarray(z_out, np.float32), np.float32(NEAR_PLANE))
    m = np.asarray(footprint, np.float32) * np.float32(f_out) / z
    s2 = np.maximum(np.float32(sharp_px) ** 2, (np.float32(kappa) * m) ** 2 - np.float32(EPS2D))
    return (np.sqrt(s2) * z / np.float32(f_out)).astype(np.float32)
