"""Value types and policies that several packages share, below all behaviour.

- :mod:`gsdit.core.tracks`: :class:`Tracks`, dense tracks of every query-frame pixel.
- :mod:`gsdit.core.seeds`: the seed ranges that keep training and evaluation apart.
- :mod:`gsdit.core.pixels`: the pixel-coordinate conventions (gsdit continuous vs raster).
- :mod:`gsdit.core.depth`: what counts as a depth measurement.

Nothing here imports another gsdit package except :mod:`gsdit.errors`.
"""

from gsdit.core.depth import valid_depth
from gsdit.core.tracks import Tracks

__all__ = ["Tracks", "valid_depth"]
