"""The CPU rasterizer: a numba tile renderer with the semantics of :mod:`gsdit.render.rasterize`.

Design (the 3DGS pipeline of Kerbl et al. 2023, Sec. 6, mapped onto a few CPU cores):

1. **Project** (parallel over Gaussians, float64): EWA covariance, conic, the 3σ tile range that the
   footprint selects, and a tight *pixel* box outside of which α < 1/255 for certain. The box uses the
   bound α ≥ 1/255 ⇔ ½ dᵀΣ⁻¹d ≤ ln(255·o), whose ellipse has half-widths sqrt(2·ln(255·o)·Σxx) and
   sqrt(2·ln(255·o)·Σyy) (plus a small safety margin); Gaussians with o < 1/255 can never contribute and
   are dropped here. Clamping the box to the image bounds the work of huge near-plane footprints.
2. **Sort** the surviving Gaussians by camera z with a stable LSD radix sort on the float32 bit pattern
   (z > 0, so the bits order like the values); ties keep the input order, as ``torch.argsort(stable=True)``.
3. **Bin** into 16×16 tiles with a counting sort that walks the depth-sorted list, so every tile's list
   comes out sorted front to back without a per-tile sort.
4. **Composite** (parallel over tiles, float32): each tile owns its pixels, so tiles need no locks. Inside
   a tile the loop runs Gaussian-major — for each Gaussian, front to back, only the part of its box that
   lies in the tile — which touches ~(2·3.3σ)² pixels per Gaussian instead of the 256 of a pixel-major
   loop, yet gives every pixel exactly the same front-to-back sequence of fragments. To let LLVM
   vectorize, a tile is kept as two 8-column halves, each stored as 2-row × 8-column blocks of 16
   contiguous floats; a Gaussian updates the blocks its box touches with one branch-free 16-lane loop
   (lane masks for the box, the stopped pixels and the 1/255 skip; float32 only, unsigned indices, an
   inlined polynomial ``exp``, no denormals), ~2× faster than a scalar loop. A pixel that stops stores −T
   as its "done" mark; a half stops when all its pixels are done. The tile order is interleaved so that
   numba's equal split of the iteration range gives every thread a mix of busy and empty regions.

Timings (2 shared cores, noisy): ~25–30 ms for 164K one-pixel Gaussians at 512×320 — project ~4 ms,
sort ~2.5 ms, bin ~3 ms, composite ~11–16 ms — see ``benchmarks/render.py``.

The kernels compile lazily on the first call (``cache=True``: once per machine, in ``__pycache__``); all
arrays reaching them have fixed dtypes and layouts, so they never recompile per call. Calls from several
Python threads at once are not supported by numba's default threading layer.
"""

from __future__ import annotations

import functools
import math
import threading

import numba
import numpy as np
from llvmlite import ir
from numba import types
from numba.extending import intrinsic

from gsdit.errors import InputError
from gsdit.render.constants import ALPHA_MAX, ALPHA_MIN, EPS2D, NEAR_PLANE, SIGMA_EXTENT, T_MIN, TILE_SIZE

__all__ = ["rasterize_cpu"]

_F32 = np.float32
assert TILE_SIZE == 16, "_composite_tile is written for 16×16 tiles (two 8-column halves)"
_BOX_MARGIN = 0.01  # px added to the α ≥ 1/255 box against rounding; the α test decides inside it
_RADIX_BITS = 11


@intrinsic
def _f32_from_bits(typingctx, bits):  # pragma: no cover - compiled
    """Reinterpret an int32 as a float32 (an LLVM bitcast), for the exponent trick of ``_exp``."""
    sig = types.float32(types.int32)

    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], ir.FloatType())

    return sig, codegen


@intrinsic
def _bits_from_f32(typingctx, x):  # pragma: no cover - compiled
    """Reinterpret a float32 as a uint32; for x > 0 the bit patterns order like the values."""
    sig = types.uint32(types.float32)

    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], ir.IntType(32))

    return sig, codegen


@numba.njit(fastmath=True, inline="always", cache=True)
def _exp(x):  # pragma: no cover - compiled
    """float32 exp(x) for −80 <= x <= 88, and e^−80 below (Cephes expf: 2^n · p(r), |r| <= ln2/2); relative
    error ~1e-7. Below −80 the value does not matter: α < 1/255 there for any opacity under 1e32.

    Inlined and branch-free so the compositing loop vectorizes (numba's math.exp is a libm call)."""
    x = max(x, _F32(-80.0))  # e^-80 · o stays a normal float for o >= 1/255 (denormals are very slow)
    n = np.floor(x * _F32(1.4426950408889634) + _F32(0.5))
    r = x - n * _F32(0.693359375) - n * _F32(-2.12194440e-4)
    p = _F32(1.9875691500e-4)
    p = p * r + _F32(1.3981999507e-3)
    p = p * r + _F32(8.3334519073e-3)
    p = p * r + _F32(4.1665795894e-2)
    p = p * r + _F32(1.6666665459e-1)
    p = p * r + _F32(5.0000001201e-1)
    p = p * r * r + r + _F32(1.0)
    return p * _f32_from_bits((np.int32(n) + np.int32(127)) << np.int32(23))


@numba.njit(parallel=True, cache=True)
def _project(
    means, scales, opacities, colors, fx, fy, cx, cy, width, height, eps2d, params, box, tiles, valid
):  # pragma: no cover
    """Step 1 (parallel over Gaussians, float64 math).

    Fills (the first N rows of) params [N, 10] float32 (u, v, a, b, c, o, z, r, g, b) with
    Σ2D⁻¹ = [[a, b], [b, c]], the pixel box [N, 4] int32 (j0, j1, i0, i1; ends exclusive, clamped to the
    image), the tile range packed in a uint64 [N] (tx0 | tx1 << 16 | ty0 << 32 | ty1 << 48) and a uint8
    validity flag [N]."""
    n = means.shape[0]
    ntx = (width + TILE_SIZE - 1) // TILE_SIZE
    nty = (height + TILE_SIZE - 1) // TILE_SIZE
    iso = scales.shape[1] == 1
    for k in numba.prange(n):
        valid[k] = 0
        x, y, z = np.float64(means[k, 0]), np.float64(means[k, 1]), np.float64(means[k, 2])
        o = np.float64(opacities[k])
        sx = np.float64(scales[k, 0])
        sy = sx if iso else np.float64(scales[k, 1])
        sz = sx if iso else np.float64(scales[k, 2])
        ok = z > NEAR_PLANE and o >= _F32(ALPHA_MIN)  # o < 1/255 can never give α >= 1/255
        ok = ok and math.isfinite(x) and math.isfinite(y) and math.isfinite(o)
        ok = ok and math.isfinite(sx) and math.isfinite(sy) and math.isfinite(sz)
        ok = (
            ok and math.isfinite(colors[k, 0]) and math.isfinite(colors[k, 1]) and math.isfinite(colors[k, 2])
        )
        if not ok:
            continue
        vx, vy, vz = sx * sx, sy * sy, sz * sz
        # Σ2D = J Σ3D Jᵀ + eps2d·I, J = [[fx/z, 0, −fx·x/z²], [0, fy/z, −fy·y/z²]]
        iz = 1.0 / z
        j00, j11 = fx * iz, fy * iz
        j02, j12 = -j00 * x * iz, -j11 * y * iz
        sxx = j00 * j00 * vx + j02 * j02 * vz
        sxy = j02 * j12 * vz
        syy = j11 * j11 * vy + j12 * j12 * vz
        det = vx * vy * (j00 * j11) ** 2 + vz * (vx * (j00 * j12) ** 2 + vy * (j02 * j11) ** 2)
        det = det + eps2d * (sxx + syy) + eps2d * eps2d  # Cauchy–Binet: no cancellation
        sxx += eps2d
        syy += eps2d
        idet = 1.0 / det
        lam_max = 0.5 * (sxx + syy) + math.sqrt((0.5 * (sxx - syy)) ** 2 + sxy * sxy)
        r = np.ceil(SIGMA_EXTENT * math.sqrt(lam_max))
        u = np.float32(j00 * x + cx)
        v = np.float32(j11 * y + cy)
        a, b, c = np.float32(syy * idet), np.float32(-sxy * idet), np.float32(sxx * idet)
        ok = math.isfinite(u) and math.isfinite(v) and math.isfinite(r)
        if not (ok and math.isfinite(a) and math.isfinite(b) and math.isfinite(c)):
            continue
        # Tiles overlapped by the square [u−r, u+r]×[v−r, v+r] (float32, as the twin and gsplat).
        rt = np.float32(r) / _F32(TILE_SIZE)
        ut, vt = u / _F32(TILE_SIZE), v / _F32(TILE_SIZE)
        tx0 = min(max(np.floor(ut - rt), 0.0), ntx)
        tx1 = min(max(np.ceil(ut + rt), 0.0), ntx)
        ty0 = min(max(np.floor(vt - rt), 0.0), nty)
        ty1 = min(max(np.ceil(vt + rt), 0.0), nty)
        if tx1 <= tx0 or ty1 <= ty0:  # the footprint misses the image
            continue
        # Pixels whose centre j + 0.5 can see α >= 1/255: |j + 0.5 − u| <= ext·sqrt(Σxx).
        ext = math.sqrt(2.0 * max(math.log(255.0 * o), 0.0))
        hx = ext * math.sqrt(sxx) + _BOX_MARGIN
        hy = ext * math.sqrt(syy) + _BOX_MARGIN
        box[k, 0] = int(min(max(np.ceil(u - 0.5 - hx), 0.0), width))
        box[k, 1] = int(min(max(np.floor(u - 0.5 + hx) + 1.0, 0.0), width))
        box[k, 2] = int(min(max(np.ceil(v - 0.5 - hy), 0.0), height))
        box[k, 3] = int(min(max(np.floor(v - 0.5 + hy) + 1.0, 0.0), height))
        tiles[k] = np.uint64(tx0) | np.uint64(tx1) << 16 | np.uint64(ty0) << 32 | np.uint64(ty1) << 48
        params[k, 0] = u
        params[k, 1] = v
        params[k, 2] = a
        params[k, 3] = b
        params[k, 4] = c
        params[k, 5] = np.float32(o)
        params[k, 6] = np.float32(z)
        params[k, 7] = colors[k, 0]
        params[k, 8] = colors[k, 1]
        params[k, 9] = colors[k, 2]
        valid[k] = 1


@numba.njit(cache=True)
def _sort_by_depth(params, tiles, valid, n, ids, keys, pay, ids2, keys2, pay2):  # pragma: no cover
    """Step 2. The valid Gaussians' ids and packed tile ranges, stably sorted by z.

    LSD radix sort (11-bit digits) of the float32 bit patterns, which order like the values for z > 0;
    the tile ranges ride along so that binning reads them sequentially. The six buffers hold >= n items;
    returns views of the two that hold the result."""
    m = 0
    for k in range(n):
        if valid[k]:
            ids[m] = k
            keys[m] = _bits_from_f32(params[k, 6])
            pay[m] = tiles[k]
            m += 1
    nb = 1 << _RADIX_BITS
    mask = np.uint32(nb - 1)
    hist = np.empty(nb, np.int64)
    for shift in range(0, 32, _RADIX_BITS):
        sh = np.uint32(shift)
        hist[:] = 0
        for q in range(m):
            hist[(keys[q] >> sh) & mask] += 1
        if hist.max() == m:  # one digit value only: this pass would move nothing
            continue
        total = 0
        for d in range(nb):
            cnt = hist[d]
            hist[d] = total
            total += cnt
        for q in range(m):
            d = (keys[q] >> sh) & mask
            pos = hist[d]
            hist[d] = pos + 1
            keys2[pos] = keys[q]
            ids2[pos] = ids[q]
            pay2[pos] = pay[q]
        keys, keys2 = keys2, keys
        ids, ids2 = ids2, ids
        pay, pay2 = pay2, pay
    return ids[:m], pay[:m]


@numba.njit(cache=True)
def _count_tiles(tiles, ntx, counts):  # pragma: no cover
    """Step 3a. Prefix sums of the Gaussians per tile into counts [n_tiles + 1]; returns the total."""
    counts[:] = 0
    m16 = np.uint64(0xFFFF)
    for q in range(tiles.shape[0]):
        tr = tiles[q]
        tx0, tx1 = np.int64(tr & m16), np.int64((tr >> 16) & m16)
        ty0, ty1 = np.int64((tr >> 32) & m16), np.int64(tr >> 48)
        for ty in range(ty0, ty1):
            for tx in range(tx0, tx1):
                counts[ty * ntx + tx + 1] += 1
    for t in range(counts.shape[0] - 1):
        counts[t + 1] += counts[t]
    return counts[-1]


@numba.njit(cache=True)
def _fill_tiles(ids, tiles, ntx, counts, cursor, isect):  # pragma: no cover
    """Step 3b. Counting sort of the (tile, Gaussian) pairs; each tile's list keeps the depth order.
    Tile t's Gaussians end up in isect[counts[t]:counts[t + 1]]."""
    m16 = np.uint64(0xFFFF)
    cursor[:] = counts[:-1]
    for q in range(ids.shape[0]):
        g = ids[q]
        tr = tiles[q]
        tx0, tx1 = np.int64(tr & m16), np.int64((tr >> 16) & m16)
        ty0, ty1 = np.int64((tr >> 32) & m16), np.int64(tr >> 48)
        for ty in range(ty0, ty1):
            for tx in range(tx0, tx1):
                t = ty * ntx + tx
                isect[cursor[t]] = g
                cursor[t] += 1


@numba.njit(fastmath=True, cache=True)
def _composite_tile(t, offsets, isect, params, box, background, ntx, rgb, alpha, depth):  # pragma: no cover
    """Step 4 for tile t (float32): front-to-back compositing of the tile's Gaussians into its pixels.

    The 16×16 tile is done as two 8-column halves. A half's pixels are stored as 8 blocks of 2 rows × 8
    columns, 16 contiguous floats each; for each Gaussian (front to back) the blocks that its box touches
    are evaluated branch-free with a lane mask, in float32 only, so that LLVM vectorizes the 16 lanes
    (8-wide AVX). Every pixel still sees exactly the fragment sequence of a pixel-major loop."""
    height, width = alpha.shape
    ty = t // ntx
    tx = t - ty * ntx
    y0 = ty * 16
    y1 = min(y0 + 16, height)
    lane_c = np.empty(16, np.float32)  # lane → column (0..7) and row (0..1) inside its 2×8 block
    lane_r = np.empty(16, np.float32)
    lane_x = np.empty(16, np.float32)  # pixel-centre x of the lane
    for q in range(16):
        lane_c[q] = _F32(q & 7)
        lane_r[q] = _F32(q >> 3)
    for half in range(2):
        x0 = tx * 16 + 8 * half
        if x0 >= width:
            break
        x1 = min(x0 + 8, width)
        n_pix = (x1 - x0) * (y1 - y0)
        for q in range(16):
            lane_x[q] = _F32(x0 + (q & 7)) + _F32(0.5)
        T = np.ones(128, np.float32)  # transmittance; −T once the pixel has stopped
        acc = np.zeros((5, 128), np.float32)  # Σ w·r, Σ w·g, Σ w·b, Σ w·z, Σ w
        n_done = 0
        for s in range(offsets[t], offsets[t + 1]):
            g = isect[s]
            jlo, jhi = max(box[g, 0] - x0, 0), min(box[g, 1] - x0, 8)
            if jhi <= jlo:  # the box misses this half
                continue
            ilo, ihi = max(box[g, 2] - y0, 0), min(box[g, 3] - y0, 16)
            u, v, ca, cb, cc = params[g, 0], params[g, 1], params[g, 2], params[g, 3], params[g, 4]
            o, zg, cr, cg, cbl = params[g, 5], params[g, 6], params[g, 7], params[g, 8], params[g, 9]
            c_lo, c_hi, r_lo, r_hi = _F32(jlo), _F32(jhi), _F32(ilo), _F32(ihi)
            stops = _F32(0.0)
            for blk in range(ilo >> 1, (ihi + 1) >> 1):
                base = np.uint64(blk * 16)  # unsigned: no negative-index wraparound, so LLVM vectorizes
                r0 = _F32(2 * blk)
                dy0 = _F32(y0 + 2 * blk) + _F32(0.5) - v
                for q in range(16):
                    p = base + np.uint64(q)
                    t_now = T[p]
                    dx = lane_x[q] - u
                    dy = dy0 + lane_r[q]
                    power = _F32(0.5) * (ca * dx * dx + cc * dy * dy) + cb * dx * dy  # ½ dᵀΣ⁻¹d
                    al = min(_F32(ALPHA_MAX), o * _exp(-power))
                    t_next = t_now * (_F32(1.0) - al)
                    r = r0 + lane_r[q]
                    live = (lane_c[q] >= c_lo) & (lane_c[q] < c_hi) & (r >= r_lo) & (r < r_hi)
                    live = live & (t_now > _F32(0.0)) & (al >= _F32(ALPHA_MIN))
                    stop = live & (t_next < _F32(T_MIN))  # stop before adding this fragment
                    add = live & (t_next >= _F32(T_MIN))
                    w = (al if add else _F32(0.0)) * t_now  # select first: masked lanes make no denormals
                    T[p] = -t_now if stop else (t_next if add else t_now)
                    acc[0, p] += w * cr
                    acc[1, p] += w * cg
                    acc[2, p] += w * cbl
                    acc[3, p] += w * zg
                    acc[4, p] += w
                    stops += _F32(1.0) if stop else _F32(0.0)
            n_done += int(stops)
            if n_done == n_pix:  # every pixel of this half has stopped
                break
        for i in range(y0, y1):
            for j in range(x0, x1):
                p = (i - y0) * 8 + (j - x0)
                t_fin = abs(T[p])
                rgb[i, j, 0] = acc[0, p] + t_fin * background[0]
                rgb[i, j, 1] = acc[1, p] + t_fin * background[1]
                rgb[i, j, 2] = acc[2, p] + t_fin * background[2]
                alpha[i, j] = _F32(1.0) - t_fin
                depth[i, j] = acc[3, p] / acc[4, p] if acc[4, p] > _F32(0.0) else _F32(0.0)


@numba.njit(parallel=True, cache=True)
def _composite(order, offsets, isect, params, box, background, ntx, rgb, alpha, depth):  # pragma: no cover
    """Step 4 (parallel over tiles): every tile owns its pixels, so tiles run without locks."""
    for k in numba.prange(order.shape[0]):
        _composite_tile(order[k], offsets, isect, params, box, background, ntx, rgb, alpha, depth)


def _c32(x: np.ndarray) -> np.ndarray:
    """C-contiguous, writeable float32: one array type per argument, so the kernels compile only once."""
    x = np.ascontiguousarray(x, np.float32)
    return x if x.flags.writeable else x.copy()


class _Workspace:
    """Per-thread buffers reused across calls (they only grow), so a frame allocates little but its output.

    About 110 bytes per Gaussian plus 4 per (tile, Gaussian) pair stay allocated after the largest call."""

    def __init__(self) -> None:
        self.n = self.n_isect = self.n_tiles = -1

    def gaussians(self, n: int) -> None:
        if n > self.n:
            n = max(n, int(1.25 * self.n))
            self.params = np.empty((n, 10), np.float32)
            self.box = np.empty((n, 4), np.int32)
            self.tiles = np.empty(n, np.uint64)
            self.valid = np.empty(n, np.uint8)
            self.sort = tuple(np.empty(n, dt) for dt in (np.int32, np.uint32, np.uint64) * 2)
            self.n = n

    def tile_counts(self, n_tiles: int) -> None:
        if n_tiles > self.n_tiles:
            self.counts = np.empty(n_tiles + 1, np.int64)
            self.cursor = np.empty(n_tiles, np.int64)
            self.n_tiles = n_tiles

    def intersections(self, n: int) -> None:
        if n > self.n_isect:
            self.n_isect = max(n, int(1.25 * self.n_isect))
            self.isect = np.empty(self.n_isect, np.int32)


_local = threading.local()


@functools.lru_cache(maxsize=16)
def _tile_order(n_tiles: int, n_threads: int) -> np.ndarray:
    """Tiles r, r + T, r + 2T, ... for each thread r: numba's equal split then spreads every share."""
    order = np.concatenate([np.arange(r, n_tiles, n_threads) for r in range(n_threads)])
    order.flags.writeable = False
    return order


def rasterize_cpu(
    means: np.ndarray,  # [N, 3] float32
    colors: np.ndarray,  # [N, 3] float32
    opacities: np.ndarray,  # [N] float32
    scales: np.ndarray,  # [N] or [N, 3] float32
    K: np.ndarray,  # [3, 3] float64
    width: int,
    height: int,
    background: np.ndarray,  # [3] float32
    eps2d: float = EPS2D,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Render with the numba kernels; returns float32 rgb [H, W, 3], alpha [H, W], depth [H, W]."""
    f32 = np.float32
    means, colors, opacities, background = (_c32(x) for x in (means, colors, opacities, background))
    n = len(means)
    scales = _c32(scales).reshape(n, -1) if n else np.zeros((0, 3), f32)  # [N, 1] or [N, 3]
    fx, fy, cx, cy = (float(K[0, 0]), float(K[1, 1]), float(K[0, 2]), float(K[1, 2]))
    width, height = int(width), int(height)
    ntx, nty = -(-width // TILE_SIZE), -(-height // TILE_SIZE)
    if max(ntx, nty) >= 1 << 16:  # tile ranges are packed as 16-bit fields
        raise InputError(f"width and height must be below {TILE_SIZE << 16} for the cpu backend")
    ws = getattr(_local, "workspace", None) or _Workspace()
    _local.workspace = ws
    ws.gaussians(max(n, 1))
    ws.tile_counts(ntx * nty)

    # 1. project, 2. sort by depth, 3. bin into tiles, 4. composite.
    params, box, tiles, valid = ws.params, ws.box, ws.tiles, ws.valid
    _project(
        means,
        scales,
        opacities,
        colors,
        fx,
        fy,
        cx,
        cy,
        width,
        height,
        float(eps2d),
        params,
        box,
        tiles,
        valid,
    )
    ids, tiles_sorted = _sort_by_depth(params, tiles, valid, n, *ws.sort)
    counts = ws.counts[: ntx * nty + 1]
    ws.intersections(int(_count_tiles(tiles_sorted, ntx, counts)))
    _fill_tiles(ids, tiles_sorted, ntx, counts, ws.cursor[: ntx * nty], ws.isect)
    rgb = np.empty((height, width, 3), f32)
    alpha = np.empty((height, width), f32)
    depth = np.empty((height, width), f32)
    order = _tile_order(ntx * nty, numba.get_num_threads())
    _composite(order, counts, ws.isect, params, box, background, ntx, rgb, alpha, depth)
    return rgb, alpha, depth
