"""TAP-Vid metrics: occlusion accuracy, < δ^x position accuracy and Average Jaccard (Doersch et al. 2022).

:func:`compute_tapvid_metrics` takes the same arguments, shapes and conventions and returns the same keys
as ``compute_tapvid_metrics`` in ``tapnet/tapvid/evaluation_datasets.py`` (google-deepmind/tapnet), so
published TAP-Vid numbers carry over. Its semantics, point by point:

- Inputs are *raster* coordinates of the 256×256 evaluation frames (pixel centres at integers, see
  :func:`continuous_to_raster`); ``query_points`` are (t, y, x), tracks are (x, y).
- The query frame of each track is ``round(t)`` (NumPy's round-half-to-even). ``query_mode="first"``
  evaluates only the frames *after* it (the reader's queries are the first visible point, so earlier
  frames are known to be occluded); ``"strided"`` evaluates every frame except the query frame itself.
- A prediction is within δ when its squared distance to the ground truth is strictly less than δ²
  (δ ∈ {1, 2, 4, 8, 16} px): a point exactly δ px away is *not* within δ.
- ``pts_within_δ`` = #(gt visible ∧ within δ) / #(gt visible), ignoring the predicted occlusion.
- ``jaccard_δ`` = TP / (TP + FN + FP) with TP = gt visible ∧ pred visible ∧ within δ, TP + FN = #(gt
  visible), FP = pred visible ∧ (gt occluded ∨ not within δ). A visible prediction that is too far is
  thus counted twice: as a false positive and (through the visible ground truth) as a false negative.
- ``average_jaccard`` and ``average_pts_within_thresh`` are the plain means over the five thresholds.
- All counts run over the evaluated frames of a video (or of a track with ``get_trackwise_metrics``); an
  empty denominator gives NaN (0/0), exactly as the official code does, without a warning here.

gsdit itself uses continuous pixel coordinates (pixel centre (j+0.5, i+0.5), DESIGN.md); the two helpers
:func:`continuous_to_raster` and :func:`raster_to_continuous` convert in both directions.
"""

from __future__ import annotations

import numpy as np

from gsdit.core.pixels import continuous_to_raster, raster_to_continuous
from gsdit.errors import InputError

__all__ = [
    "THRESHOLDS",
    "QUERY_MODES",
    "compute_tapvid_metrics",
    "evaluation_mask",
    "query_frame_indices",
    "continuous_to_raster",
    "raster_to_continuous",
]

THRESHOLDS: tuple[int, ...] = (1, 2, 4, 8, 16)
"""Pixel thresholds δ of the TAP-Vid metrics, in 256×256 raster pixels."""

QUERY_MODES: tuple[str, ...] = ("first", "strided")


def _as_bool(name: str, x: object) -> np.ndarray:
    """A boolean array from bools or from a numeric array holding only 0 and 1."""
    a = np.asarray(x)
    if a.dtype == bool:
        return a
    if np.issubdtype(a.dtype, np.number) and np.all((a == 0) | (a == 1)):
        return a != 0
    raise InputError(f"{name} must be a boolean array (True = occluded), got dtype {a.dtype}")


def query_frame_indices(query_points: np.ndarray, num_frames: int) -> np.ndarray:
    """Integer query frame of each track: ``round(query_points[..., 0])``, checked to lie in the clip."""
    t = np.round(np.asarray(query_points, dtype=np.float64)[..., 0]).astype(np.int64)
    if t.size and (t.min() < 0 or t.max() >= num_frames):
        raise InputError(
            f"query_points frame index must lie in 0..{num_frames - 1}, got {int(t.min())}..{int(t.max())}"
        )
    return t


def evaluation_mask(
    query_points: np.ndarray,  # [..., n, 3] (t, y, x)
    num_frames: int,
    query_mode: str,
) -> np.ndarray:  # [..., n, T] bool
    """Which (track, frame) pairs the TAP-Vid metrics count.

    ``"first"``: the frames strictly after the query frame; ``"strided"``: all frames but the query frame.
    """
    if query_mode not in QUERY_MODES:
        raise InputError(f"query_mode must be one of {QUERY_MODES}, got {query_mode!r}")
    q = query_frame_indices(query_points, num_frames)[..., None]  # [..., n, 1]
    t = np.arange(num_frames)
    return t > q if query_mode == "first" else t != q


def compute_tapvid_metrics(
    query_points: np.ndarray,  # [b, n, 3] (t, y, x), raster pixels
    gt_occluded: np.ndarray,  # [b, n, T] bool, True = occluded
    gt_tracks: np.ndarray,  # [b, n, T, 2] (x, y), raster pixels
    pred_occluded: np.ndarray,  # [b, n, T] bool
    pred_tracks: np.ndarray,  # [b, n, T, 2] (x, y)
    query_mode: str,
    get_trackwise_metrics: bool = False,
) -> dict[str, np.ndarray]:  # each [b] (or [b, n] with get_trackwise_metrics)
    """TAP-Vid metrics of each video (or each track), as the official TAP-Vid evaluation computes them.

    Returns ``occlusion_accuracy``, ``pts_within_{δ}``, ``jaccard_{δ}`` for δ in :data:`THRESHOLDS`,
    ``average_jaccard`` and ``average_pts_within_thresh``, each a float64 array of shape [b] (or [b, n]).
    The benchmark number is the mean over videos (the paper multiplies by 100). See the module docstring
    for the exact counting rules.
    """
    gt_xy = np.asarray(gt_tracks, dtype=np.float64)
    pred_xy = np.asarray(pred_tracks, dtype=np.float64)
    query_points = np.asarray(query_points, dtype=np.float64)
    gt_occ = _as_bool("gt_occluded", gt_occluded)
    pred_occ = _as_bool("pred_occluded", pred_occluded)
    if gt_xy.ndim != 4 or gt_xy.shape[-1] != 2:
        raise InputError(f"gt_tracks must be [b, n, T, 2], got {gt_xy.shape}")
    b, n, T, _ = gt_xy.shape
    if pred_xy.shape != gt_xy.shape:
        raise InputError(f"pred_tracks must be {gt_xy.shape} like gt_tracks, got {pred_xy.shape}")
    for name, occ in (("gt_occluded", gt_occ), ("pred_occluded", pred_occ)):
        if occ.shape != (b, n, T):
            raise InputError(f"{name} must be {(b, n, T)}, got {occ.shape}")
    if query_points.shape != (b, n, 3):
        raise InputError(f"query_points must be {(b, n, 3)} (t, y, x), got {query_points.shape}")

    evaluated = evaluation_mask(query_points, T, query_mode)  # [b, n, T]
    axes = (2,) if get_trackwise_metrics else (1, 2)

    def count(x: np.ndarray) -> np.ndarray:
        return np.sum(x & evaluated, axis=axes)

    gt_visible, pred_visible = ~gt_occ, ~pred_occ
    num_gt_visible = count(gt_visible)  # TP + FN
    sq_error = np.sum(np.square(pred_xy - gt_xy), axis=-1)  # [b, n, T]

    metrics: dict[str, np.ndarray] = {}
    pts_within, jaccards = [], []
    with np.errstate(invalid="ignore", divide="ignore"):  # 0/0 -> NaN, as in the official code
        metrics["occlusion_accuracy"] = count(gt_occ == pred_occ) / count(np.ones_like(gt_occ))
        for delta in THRESHOLDS:
            close = sq_error < delta * delta  # strict: exactly δ px away is not within δ
            hit = close & gt_visible
            frac = count(hit) / num_gt_visible
            true_pos = count(hit & pred_visible)
            false_pos = count(pred_visible & ~hit)  # predicted visible, but gt occluded or too far
            jac = true_pos / (num_gt_visible + false_pos)
            metrics[f"pts_within_{delta}"] = frac
            metrics[f"jaccard_{delta}"] = jac
            pts_within.append(frac)
            jaccards.append(jac)
    metrics["average_jaccard"] = np.mean(np.stack(jaccards), axis=0)
    metrics["average_pts_within_thresh"] = np.mean(np.stack(pts_within), axis=0)
    return metrics
