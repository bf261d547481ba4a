"""Procedural solid textures, evaluated in an object's own local frame.

A texture is a function of the local 3-D point ``p`` (metres) only, so a surface point keeps its
colour while its object moves: the exact dense tracks of later stages rest on this. Every layer is
band-limited by the pixel footprint ``w`` (metres) of the ray that sees the point, so distant or
grazing surfaces fade to their mean colour instead of aliasing into noise:

* hashed-colour cells of size ``s`` (``s`` = the object's ``tex_scale``), one palette entry per cell,
  faded to the palette mean as ``w`` goes from ``0.4 s`` to ``0.7 s``;
* a box-filtered 3-D checker of cell ``s / 3`` (exact box filter per axis: the integral of a square
  wave is a triangle wave) plus a hashed brightness per fine cell;
* two octaves of trilinear value noise (periods ``s / 2`` and ``s / 5``), each faded out as the
  footprint approaches half its period.

All functions are numba kernels (compiled lazily on first call, cached on disk). Integer hashing works
on the low 32 bits, so results are identical on every platform.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

__all__ = ["hash3", "value_noise", "filtered_square", "texture_rgb", "texture_points"]

_M32 = 0xFFFFFFFF


@nb.njit(cache=True, inline="always")
def hash3(ix: int, iy: int, iz: int, seed: int) -> int:
    """A 32-bit integer hash of a lattice cell and a seed (murmur-style finaliser)."""
    h = (seed * 0x9E3779B1) & _M32
    h = (h ^ ((ix * 0x85EBCA77) & _M32)) & _M32
    h = (h * 0x27D4EB2F + ((iy * 0xC2B2AE3D) & _M32)) & _M32
    h = (h ^ ((iz * 0x165667B1) & _M32)) & _M32
    h ^= h >> 15
    h = (h * 0x2C1B3C6D) & _M32
    h ^= h >> 12
    h = (h * 0x297A2D39) & _M32
    h ^= h >> 15
    return h


@nb.njit(cache=True, inline="always")
def _unit(h: int) -> float:
    """Hash → [0, 1)."""
    return h * (1.0 / 4294967296.0)


@nb.njit(cache=True, inline="always")
def _clamp01(x: float) -> float:
    return min(1.0, max(0.0, x))


@nb.njit(cache=True)
def value_noise(x: float, y: float, z: float, seed: int) -> float:
    """Trilinear value noise with unit lattice period and smoothstep weights, in [0, 1]."""
    fx = math.floor(x)
    fy = math.floor(y)
    fz = math.floor(z)
    ix = int(fx)
    iy = int(fy)
    iz = int(fz)
    ux = x - fx
    uy = y - fy
    uz = z - fz
    ux = ux * ux * (3.0 - 2.0 * ux)
    uy = uy * uy * (3.0 - 2.0 * uy)
    uz = uz * uz * (3.0 - 2.0 * uz)
    acc = 0.0
    for c in range(8):
        dx = c & 1
        dy = (c >> 1) & 1
        dz = (c >> 2) & 1
        wgt = (ux if dx else 1.0 - ux) * (uy if dy else 1.0 - uy) * (uz if dz else 1.0 - uz)
        acc += wgt * _unit(hash3(ix + dx, iy + dy, iz + dz, seed))
    return acc


@nb.njit(cache=True, inline="always")
def _tri(x: float) -> float:
    """Integral of the square wave q(x) = +1 on even cells, −1 on odd cells: a triangle wave."""
    m = x - 2.0 * math.floor(0.5 * x)  # x mod 2
    return 1.0 - abs(m - 1.0)


@nb.njit(cache=True)
def filtered_square(x: float, w: float) -> float:
    """Square wave ±1 of unit cells averaged over a box of width ``w`` (cell units) centred at ``x``."""
    if w < 1e-6:
        return 1.0 if (int(math.floor(x)) & 1) == 0 else -1.0
    return (_tri(x + 0.5 * w) - _tri(x - 0.5 * w)) / w


@nb.njit(cache=True)
def texture_rgb(
    px: float,
    py: float,
    pz: float,
    w: float,  # pixel footprint in metres
    seed: int,
    scale: float,
    palette: np.ndarray,  # [P, 3] float64
    npal: int,
) -> tuple[float, float, float]:
    """Colour (float RGB in [0, 1]) of the local point ``p`` seen with footprint ``w``."""
    # Per-object offsets keep surfaces (e.g. the plane z = 0) away from lattice boundaries.
    ox = 0.19 + 0.6 * _unit(hash3(1, 2, 3, seed))
    oy = 0.19 + 0.6 * _unit(hash3(4, 5, 6, seed))
    oz = 0.19 + 0.6 * _unit(hash3(7, 8, 9, seed))
    # 1. Hashed-colour cells of size s.
    ux = px / scale + ox
    uy = py / scale + oy
    uz = pz / scale + oz
    wc = w / scale
    k = hash3(int(math.floor(ux)), int(math.floor(uy)), int(math.floor(uz)), seed) % npal
    mr = 0.0
    mg = 0.0
    mb = 0.0
    for q in range(npal):
        mr += palette[q, 0]
        mg += palette[q, 1]
        mb += palette[q, 2]
    mr /= npal
    mg /= npal
    mb /= npal
    fa = _clamp01((0.7 - wc) / 0.3)
    r = mr + fa * (palette[k, 0] - mr)
    g = mg + fa * (palette[k, 1] - mg)
    b = mb + fa * (palette[k, 2] - mb)
    # 2. Fine checker (cell s/3), box-filtered per axis, and a hashed brightness per fine cell.
    vx = 3.0 * ux + 0.5
    vy = 3.0 * uy + 0.5
    vz = 3.0 * uz + 0.5
    w2 = 3.0 * wc
    chk = filtered_square(vx, w2) * filtered_square(vy, w2) * filtered_square(vz, w2)
    jit = _unit(hash3(int(math.floor(vx)), int(math.floor(vy)), int(math.floor(vz)), seed + 101)) - 0.5
    fb = _clamp01((0.5 - w2) / 0.25)
    gain = 1.0 + 0.22 * chk + 0.3 * fb * jit
    # 3. Two octaves of value noise, periods s/2 and s/5.
    n1 = value_noise(2.0 * ux, 2.0 * uy, 2.0 * uz, seed + 202) - 0.5
    n2 = value_noise(5.0 * ux, 5.0 * uy, 5.0 * uz, seed + 303) - 0.5
    f1 = _clamp01((0.5 - 2.0 * wc) / 0.25)
    f2 = _clamp01((0.5 - 5.0 * wc) / 0.25)
    gain *= 1.0 + 0.45 * f1 * n1 + 0.35 * f2 * n2
    return _clamp01(r * gain), _clamp01(g * gain), _clamp01(b * gain)


@nb.njit(cache=True)
def texture_points(
    points: np.ndarray,  # [N, 3] float64 local points
    w: float,
    seed: int,
    scale: float,
    palette: np.ndarray,  # [P, 3] float64
) -> np.ndarray:  # [N, 3] float64
    """Unshaded texture colour of many local points of one object (for inspection and tests)."""
    out = np.empty((points.shape[0], 3))
    for n in range(points.shape[0]):
        r, g, b = texture_rgb(
            points[n, 0], points[n, 1], points[n, 2], w, seed, scale, palette, palette.shape[0]
        )
        out[n, 0] = r
        out[n, 1] = g
        out[n, 2] = b
    return out
