"""Pixel-coordinate conventions (DESIGN.md): gsdit's continuous pixels and the TAP-Vid raster.

gsdit puts the centre of pixel (row i, column j) at (j + 0.5, i + 0.5); the official TAP-Vid evaluation
puts pixel centres at integers and rescales between resolutions by multiplication.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from gsdit.errors import InputError

__all__ = ["RASTER_HW", "continuous_to_raster", "raster_to_continuous"]

RASTER_HW: tuple[int, int] = (256, 256)
"""The official evaluation raster (every video resized to 256×256)."""


def _hw_ratio(num_hw: Sequence[int], den_hw: Sequence[int]) -> np.ndarray:
    """(x, y) scale factors num/den from two (height, width) pairs."""
    (nh, nw), (dh, dw) = num_hw, den_hw
    if min(nh, nw, dh, dw) <= 0:
        raise InputError(f"image sizes must be positive, got {tuple(num_hw)} and {tuple(den_hw)}")
    return np.array([nw / dw, nh / dh], dtype=np.float64)


def continuous_to_raster(
    xy: np.ndarray,  # [..., 2] gsdit continuous pixels of a (H, W) image
    image_hw: Sequence[int] | None = None,
    raster_hw: Sequence[int] = RASTER_HW,
) -> np.ndarray:  # [..., 2] official raster pixels of the (raster_hw) evaluation frames
    """gsdit continuous pixel coordinates -> TAP-Vid raster coordinates.

    gsdit puts pixel centres at j+0.5; TAP-Vid raster coordinates put them at integers, so at one
    resolution ``raster = xy - 0.5``. With ``image_hw`` (the size of the image ``xy`` refers to) the result
    is rescaled to ``raster_hw`` (default 256×256) the way the official readers rescale raster coordinates
    between resolutions: by multiplication (``points * [W, H]``), with no half-pixel shift.
    """
    r = np.asarray(xy, dtype=np.float64) - 0.5
    if image_hw is not None:
        r = r * _hw_ratio(raster_hw, image_hw)
    return r


def raster_to_continuous(
    xy: np.ndarray,  # [..., 2] official raster pixels of the (raster_hw) evaluation frames
    raster_hw: Sequence[int] = RASTER_HW,
    image_hw: Sequence[int] | None = None,
) -> np.ndarray:  # [..., 2] gsdit continuous pixels
    """TAP-Vid raster coordinates -> gsdit continuous pixels, inverse of :func:`continuous_to_raster`.

    Without ``image_hw`` the result refers to the raster frames themselves (``xy + 0.5``); with it, to an
    image of that size (``xy * image/raster + 0.5``).
    """
    r = np.asarray(xy, dtype=np.float64)
    if image_hw is not None:
        r = r * _hw_ratio(image_hw, raster_hw)
    return r + 0.5
