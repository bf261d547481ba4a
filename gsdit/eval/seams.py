"""Seams of a video made of overlapping windows: how much larger the frame-to-frame change is where one
window hands over to the next than inside the windows.

d_i = mean |f_{i+1} − f_i| over pixels and channels (frame pair i, in the frames' own units: 0–255 levels
for uint8). The pairs of a seam are those that touch the frames two consecutive windows share, i.e. pairs
i = s_{k+1} − 1 … e_k for window k ending at frame e_k (inclusive) and window k+1 starting at s_{k+1}
(a hard cut at one frame, s_{k+1} = e_k + 1, is the single pair e_k). Every other pair lies inside one
window: their median is the reference, and a seam's ratio is the largest of its pairs' differences over
that median. A seamless video has ratios near 1; a jump shows as a ratio well above it.

CogVideoX's causal VAE decodes each latent frame into 4 frames, and the change between frames is not even
over those 4: with the first small CPU-trained GS-DiT (25 steps), d_i ran 1.5, 1.2, 0.85, 0.55 × the median
at every latent frame, inside windows as much as at seams. The *phase-matched* ratio therefore compares each
seam pair with the inside-window pairs of the same phase, i mod ``phase`` (window starts are whole latent
frames, multiples of ``phase``): ``phase_ratio`` is the largest of a seam's d_i over the median of its
phase. A window boundary that adds nothing to the VAE's own 4-frame rhythm has a phase ratio near 1.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

__all__ = ["frame_differences", "seam_report"]


def frame_differences(frames: np.ndarray) -> np.ndarray:  # [N, ...] -> [N-1] float64
    """Mean absolute difference between consecutive frames (float64, in the frames' units)."""
    x = np.asarray(frames)
    if x.ndim < 2 or len(x) < 1:
        raise ValueError(f"frames must be [N, ...] with N >= 1, got shape {x.shape}")
    out = np.empty(max(len(x) - 1, 0), np.float64)
    for i in range(len(out)):  # frame by frame: no float64 copy of the whole video
        out[i] = np.abs(x[i + 1].astype(np.float64) - x[i].astype(np.float64)).mean()
    return out


def seam_report(frames: np.ndarray, windows: Sequence[tuple[int, int]], phase: int = 4) -> dict:
    """Seam ratios of ``frames`` [N, ...] generated in ``windows`` [(start, stop), ...] (stop exclusive,
    increasing starts; windows may run past N, e.g. over padding, and are clipped to the video).

    Returns a dict: ``differences`` [d_0 … d_{N−2}], ``within_median`` m, ``within_pairs`` (how many
    pairs lie inside a window) and ``within_max_ratio`` (their largest d over m: what the plain ratio reads
    where there is no seam), ``seams`` (one per pair of consecutive windows: ``windows`` [k, k+1],
    ``frames`` [s_{k+1}, e_k] shared, ``pairs`` [first, last], ``max_difference``, ``mean_difference``,
    ``ratio`` = max / m, ``mean_ratio``, ``phase_ratio``: module docstring) and ``max_ratio``,
    ``phase_medians`` (median inside-window difference per phase 0 … ``phase`` − 1 of the pair index, which
    is its phase relative to every window start when the starts are multiples of ``phase``) and
    ``max_phase_ratio``; ratios are None when no pair lies inside a window or a median is 0.
    """
    d = frame_differences(frames)
    n = len(d) + 1
    seam_pairs = np.zeros(len(d), bool)
    seams = []
    for k in range(1, len(windows)):
        end_prev = min(windows[k - 1][1], n) - 1
        start = windows[k][0]
        if start >= n:
            break
        first, last = max(start - 1, 0), min(end_prev, n - 2)
        if last < first:
            continue
        seam_pairs[first : last + 1] = True
        seams.append({"windows": [k - 1, k], "frames": [start, end_prev], "pairs": [first, last]})
    within = d[~seam_pairs]
    median = float(np.median(within)) if len(within) else None
    index = np.arange(len(d))
    phase_medians = []
    for k in range(int(phase)):
        same = d[(~seam_pairs) & (index % phase == k)]
        phase_medians.append(float(np.median(same)) if len(same) else None)
    for seam in seams:
        per_pair = [
            d[i] / phase_medians[i % phase] if phase_medians[i % phase] else None
            for i in range(seam["pairs"][0], seam["pairs"][1] + 1)
        ]
        seam["phase_ratio"] = None if None in per_pair else float(max(per_pair))
        vals = d[seam["pairs"][0] : seam["pairs"][1] + 1]
        seam["max_difference"] = float(vals.max())
        seam["mean_difference"] = float(vals.mean())
        ok = median is not None and median > 0
        seam["ratio"] = seam["max_difference"] / median if ok else None
        seam["mean_ratio"] = seam["mean_difference"] / median if ok else None
    ratios = [s["ratio"] for s in seams if s["ratio"] is not None]
    return {
        "differences": [float(v) for v in d],
        "within_median": median,
        "within_pairs": int(len(within)),
        "within_max_ratio": float(within.max()) / median if median else None,
        "seams": seams,
        "max_ratio": max(ratios) if ratios else None,
        "phase_medians": phase_medians,
        "max_phase_ratio": max(p) if (p := [s["phase_ratio"] for s in seams if s["phase_ratio"]]) else None,
    }
