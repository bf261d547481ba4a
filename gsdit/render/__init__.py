"""Gaussian rasterization with 3D Gaussian splatting semantics: ``rasterize()`` and its backends.

``rasterize`` (the public contract of DESIGN.md) dispatches to a numba CPU kernel (:mod:`.cpu`), the
readable PyTorch twin (:mod:`.reference`) or gsplat's CUDA kernels (:mod:`.gsplat_backend`); backends
are imported only when used, so importing this package does no work.
"""

from gsdit.render.constants import (
    ALPHA_MAX,
    ALPHA_MIN,
    BACKENDS,
    EPS2D,
    MAX_OPACITY,
    MAX_PIXELS,
    MAX_SCALE,
    NEAR_PLANE,
    SIGMA_EXTENT,
    T_MIN,
    TILE_SIZE,
)
from gsdit.render.rasterize import RenderOutput, gsplat_available, rasterize

__all__ = [
    "ALPHA_MAX",
    "ALPHA_MIN",
    "BACKENDS",
    "EPS2D",
    "MAX_OPACITY",
    "MAX_PIXELS",
    "MAX_SCALE",
    "NEAR_PLANE",
    "SIGMA_EXTENT",
    "TILE_SIZE",
    "T_MIN",
    "RenderOutput",
    "gsplat_available",
    "rasterize",
]
