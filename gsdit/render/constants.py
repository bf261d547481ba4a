"""The numbers of the rasterization contract (:mod:`gsdit.render.rasterize`), shared by every backend.

A leaf module: the backends and the entry point import these, and this module imports nothing of gsdit.
"""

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
]

NEAR_PLANE = 0.01  # metres: Gaussians with z <= NEAR_PLANE are culled
EPS2D = 0.3  # px²: screen-space dilation added to the diagonal of Σ2D
SIGMA_EXTENT = 3.0  # footprint radius in standard deviations of the major axis
TILE_SIZE = 16  # pixels per tile side; the footprint selects whole tiles
ALPHA_MAX = 0.99  # α is clamped to this
ALPHA_MIN = 1.0 / 255.0  # fragments with α below this are skipped
T_MIN = 1e-4  # a pixel stops once its transmittance would fall below this
MAX_OPACITY = 1e30  # opacities above this are refused (the cpu kernel's exp floor e^-80 is exact below it)
MAX_SCALE = 1e6  # metres: larger standard deviations are refused (their Σ2D overflows float32)
MAX_PIXELS = 1 << 26  # width·height above this (8192², ~67 M pixels) is refused before allocating
BACKENDS = ("auto", "cpu", "torch", "gsplat")
