"""Depth completion: a value for every pixel without a depth measurement, from its measured neighbours.

Sensor depth (Kinect, RealSense, iPhone LiDAR) has holes — about 11 % of the pixels of the 7-Scenes
recording — at object boundaries (the projector's shadow on the background), on dark, shiny or distant
surfaces. Lifted as they are, every hole is a hole in the guidance video even at the source camera.

The rule (:func:`complete_depth`), per frame, grows the measured depth into each hole ring by ring:

1. A missing pixel with measured or already filled 8-neighbours is in the current ring. Among those
   neighbours it takes the median of the ones on the **farther side**: those within a relative depth step
   ``edge`` of the farthest neighbour (``d >= d_max / (1 + edge)``). On a smooth surface all neighbours
   agree within ``edge`` and this is the plain median; across a depth edge only the background counts —
   a hole at an object boundary is the occluded background, never a smear between the two surfaces.
   (The median, not the mean: quantised sensor depth keeps its exact values, and one outlier never moves it.)
2. **Far first**: a ring pixel waits while a *measured* pixel within ``radius`` px is farther than its
   candidate by more than ``edge`` (``max_radius(d) > candidate * (1 + edge)``), so the background
   advances across a boundary hole while the foreground stays put, and the foreground never grows into
   the background's hole. A ring in which every pixel would wait fills all of them (so it always ends).
   ``radius`` should exceed the width of a boundary hole (Kinect shadows: a few px); larger ones also let
   the background win isolated holes near an edge (the sweep below).
3. Optionally, with ``rgb``, each neighbour's weight in the median is multiplied by its colour similarity
   ``exp(-|c_p - c_q|² / 2σ²)`` (σ = ``sigma_color``, 0..255 units). Measured, it changes nothing that
   matters on 7-Scenes (colour and depth are misregistered by a few px near edges) and costs 40 % more
   time, so the pipeline (:func:`gsdit.pipeline.source.with_depth`) completes without it.

The rings run on the frontier pixels only (breadth-first; each pixel is gathered a few times), so the cost
follows the holes, not the image: 19–28 ms per 640×480 7-Scenes frame (9.4 % holes; 2 shared CPU
cores), 30–38 ms with ``rgb``.

Measured by ``python benchmarks/depth_completion.py`` (``benchmarks/results/depth_completion.json``): 12
frames of the 7-Scenes recording; hidden among the MEASURED pixels: 5 % at random plus the far side of a
3-px band along every depth edge (>10 % jump), as a sensor's boundary holes lie. Median absolute error /
median relative error (mean absolute error) on the hidden pixels:

============================  =========================  ========================  ==========================
fill                          all hidden (271 k px)      random 5 %                far side of edges
============================  =========================  ========================  ==========================
this rule                     0.0 mm / 0.00 % (20.7 mm)  0.0 mm / 0.00 % (2.5 mm)  0.0 mm / 0.00 % (45.0 mm)
nearest measured pixel        0.0 mm / 0.00 % (145 mm)   0.0 mm / 0.00 % (3.1 mm)  20 mm / 0.77 % (333 mm)
plain mean of neighbours      3.0 mm / 0.18 % (145 mm)   2.0 mm / 0.12 % (2.9 mm)  131 mm / 7.6 % (335 mm)
============================  =========================  ========================  ==========================

(Kinect depth is quantised, so medians are often exactly 0.) Far-first ``radius`` 0 / 2 / 4 / 8: mean error
115 / 114 / 20.7 / 18.7 mm on all hidden pixels, 1.9 / 2.0 / 2.5 / 5.2 mm on the random ones. Hiding BOTH
sides of the band instead, the rule is wrong by design on the near half (mean 51.8 mm there, against
26.4 mm for the nearest pixel; 46.3 against 40.9 mm overall): a hole that the foreground's own pixels
surround on one side is filled from the background.

A frame without any measured pixel stays empty (nothing to grow from); every other frame ends with every
pixel finite and positive.
"""

from __future__ import annotations

import cv2
import numpy as np

from gsdit.core.depth import valid_depth
from gsdit.errors import InputError

__all__ = ["complete_depth", "DEFAULT_EDGE", "DEFAULT_RADIUS", "DEFAULT_SIGMA_COLOR"]

DEFAULT_EDGE = 0.05
"""Relative depth step that separates two surfaces (5 %)."""
DEFAULT_RADIUS = 4
"""Pixels within which a farther measured surface makes a ring pixel wait (step 2 of the rule)."""
DEFAULT_SIGMA_COLOR = 20.0
"""Colour similarity scale of step 3, in 0..255 units."""

_OFFSETS = [(dy, dx) for dy in (-1, 0, 1) for dx in (-1, 0, 1) if (dy, dx) != (0, 0)]


def complete_depth(
    depth: np.ndarray,  # [T, H, W] or [H, W] float32 metres, 0 / non-finite = no measurement
    rgb: np.ndarray | None = None,  # [T, H, W, 3] or [H, W, 3] uint8
    *,
    edge: float = DEFAULT_EDGE,
    radius: int = DEFAULT_RADIUS,
    sigma_color: float | None = DEFAULT_SIGMA_COLOR,
) -> tuple[np.ndarray, np.ndarray]:  # ([T, H, W] float32, [T, H, W] bool), or [H, W] for [H, W] input
    """Fill every pixel without a depth measurement by the edge-aware rule of the module docstring.

    Returns the completed depth and the mask of the pixels that got a value (they had none before);
    measured pixels keep their value exactly. ``sigma_color=None`` ignores ``rgb``.
    """
    depth = np.asarray(depth)
    if depth.ndim not in (2, 3):
        raise InputError(f"depth must be [H,W] or [T,H,W], got shape {depth.shape}")
    single = depth.ndim == 2
    d = np.array(depth[None] if single else depth, dtype=np.float32)
    if rgb is not None and sigma_color is not None:
        rgb = np.asarray(rgb)
        rgb = rgb[None] if rgb.ndim == 3 else rgb
        if rgb.shape != (*d.shape, 3):
            raise InputError(f"rgb must be {(*d.shape, 3)} to match the depth, got {rgb.shape}")
    else:
        rgb = None
    if not edge > 0 or radius < 0:
        raise InputError(f"edge must be > 0 and radius >= 0, got {edge} and {radius}")
    filled = np.zeros(d.shape, dtype=bool)
    for t in range(len(d)):
        filled[t] = _complete_frame(
            d[t], None if rgb is None else rgb[t], edge=edge, radius=radius, sigma_color=sigma_color
        )
    return (d[0], filled[0]) if single else (d, filled)


def _complete_frame(
    d: np.ndarray,  # [H, W] float32, filled in place
    rgb: np.ndarray | None,  # [H, W, 3] uint8
    *,
    edge: float | None,  # None: plain mean of the neighbours (no edge rule)
    radius: int,
    sigma_color: float | None,
    median: bool = True,  # False: the (weighted) mean of the neighbours
) -> np.ndarray:  # [H, W] bool: the pixels filled
    valid = valid_depth(d)
    if valid.all() or not valid.any():
        return np.zeros(d.shape, dtype=bool)
    H, W = d.shape
    W2 = W + 2
    # Padded flat arrays: a 1-px border of "never valid" pixels, so that neighbour offsets need no checks.
    dp = np.zeros((H + 2, W2), np.float32)
    dp[1:-1, 1:-1] = np.where(valid, d, 0)
    have = np.zeros((H + 2, W2), bool)
    have[1:-1, 1:-1] = valid
    inside = np.zeros((H + 2, W2), bool)
    inside[1:-1, 1:-1] = True
    dp, have, inside = dp.ravel(), have.ravel(), inside.ravel()
    offsets = np.array([dy * W2 + dx for dy, dx in _OFFSETS])
    far = None
    if edge is not None and radius > 0:  # the farthest measured depth within `radius` px (step 2)
        kernel = np.ones((2 * radius + 1, 2 * radius + 1), np.uint8)
        far = np.zeros((H + 2, W2), np.float32)
        far[1:-1, 1:-1] = cv2.dilate(np.where(valid, d, 0).astype(np.float32), kernel)
        far = far.ravel()
    colour = None
    if rgb is not None:
        colour = np.zeros((H + 2, W2, 3), np.float32)
        colour[1:-1, 1:-1] = rgb
        colour = colour.reshape(-1, 3)
    # First ring: missing pixels next to a measured one.
    ring_mask = cv2.dilate(valid.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool) & ~valid
    ys, xs = np.nonzero(ring_mask)
    ring = (ys + 1) * W2 + (xs + 1)
    while ring.size:
        nb = ring[:, None] + offsets  # [n, 8] flat indices of the neighbours
        nd = dp[nb]
        ok = have[nb]
        if edge is None:
            w = ok.astype(np.float32)
        else:
            dmax = np.where(ok, nd, 0).max(axis=1, keepdims=True)
            w = (ok & (nd * (1 + edge) >= dmax)).astype(np.float32)  # the farther side (step 1)
        if colour is not None:
            dc = colour[nb] - colour[ring][:, None]
            wc = w * np.exp(-(dc * dc).sum(-1) / (2 * sigma_color**2))
            w = np.where(wc.sum(1, keepdims=True) > 1e-6, wc, w)  # every colour far off: the side alone
        cand = _weighted_median(nd, w) if median else (w * nd).sum(1) / np.maximum(w.sum(1), 1e-12)
        take = np.ones(ring.size, bool)
        if far is not None:
            take = far[ring] <= cand * (1 + edge)  # far first (step 2)
            if not take.any():
                take[:] = True
        done = ring[take]
        dp[done] = cand[take]
        have[done] = True
        # Next ring: the pixels that wait, and the missing neighbours of the pixels just filled.
        nxt = (done[:, None] + offsets).ravel()
        nxt = nxt[inside[nxt] & ~have[nxt]]
        ring = np.unique(np.concatenate([ring[~take], nxt]))
    out = dp.reshape(H + 2, W2)[1:-1, 1:-1]
    filled = ~valid
    d[filled] = out[filled]
    return filled


def _weighted_median(values: np.ndarray, weights: np.ndarray) -> np.ndarray:  # [n, k], [n, k] -> [n]
    """Per row, the value at which the cumulative weight of the sorted values reaches half the total."""
    order = np.argsort(np.where(weights > 0, values, np.inf), axis=1)
    v = np.take_along_axis(values, order, 1)
    cw = np.cumsum(np.take_along_axis(weights, order, 1), axis=1)
    i = np.argmax(cw >= 0.5 * cw[:, -1:], axis=1)
    return v[np.arange(len(v)), i]
