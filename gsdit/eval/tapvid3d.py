"""TAPVid-3D metrics: 3D Average Jaccard, APD and occlusion accuracy (Koppula et al., NeurIPS 2024).

:func:`compute_tapvid3d_metrics` takes the same arguments (names, order and defaults), shapes and
conventions and returns the same keys as ``compute_tapvid3d_metrics`` in
``tapnet/tapvid3d/evaluation/metrics.py`` (google-deepmind/tapnet). The rules, as the official code has
them:

- Tracks are metric camera-frame points (x, y, z), compared in 3D; nothing is projected to the image.
  A prediction is within δ when ``|p̂ − p|² < r_δ²`` with the depth-adaptive radius
  ``r_δ = δ · z_gt / sqrt(fx · fy)`` — the back-projection at the ground-truth depth of a δ-pixel circle
  (δ ∈ {1, 2, 4, 8, 16} pixels of the *evaluation* resolution: the official evaluation scales the
  intrinsics so that the short image side is 256, see :func:`gsdit.eval.datasets.tapvid3d_eval_scale`).
  Only fx and fy matter; cx and cy are unused. ``use_fixed_metric_threshold`` replaces r_δ by the fixed
  radii of :data:`PIXEL_TO_FIXED_METRIC_THRESH` (metres).
- Unlike 2D TAP-Vid, every frame counts, the query frame included.
- Before the comparison the prediction is rescaled, ``p̂ ← s · p̂``, by ``scaling``:
  ``"median"`` / ``"mean"``: s = median (mean) of |p| over / median (mean) of |p̂| over the points that
  are visible in both ground truth and prediction, per video (norms clamped below at 1e-6);
  ``"median_on_queries"``: the same median, but only over each track's query-frame point;
  ``"per_trajectory"``: per track, s = z_gt / z_pred at the query frame (both clamped at 1e-12);
  ``"reproduce_2d"``: per point, s = z_gt / z_pred, which moves p̂ along its ray onto the gt depth, so
  the 3D test becomes the 2D pixel test (exactly so when fx = fy);
  ``"local_neighborhood"``: per-trajectory scaling, then for every track i all (track, frame) points
  whose ground truth lies within ``local_neighborhood_thresh`` metres of track i's ground truth *in
  the same frame* are evaluated together as one track, rescaled by track i's factor and weighted so
  that their visible points weigh as much as track i's own visible frames;
  ``"none"``: s = 1.
- ``pts_within_δ``, ``jaccard_δ``, ``occlusion_accuracy`` and the two averages are then counted as in
  2D TAP-Vid (:mod:`gsdit.eval.tapvid`), with the weights above; empty denominators give NaN.

Shapes: ``order`` names the axes of the occlusion arrays (the tracks add a trailing xyz axis): "n t"
(default), "t n", "b n t" or "b t n". Results have shape [b] (or [b, n] with
``get_trackwise_metrics``); unbatched input counts as b = 1. ``"local_neighborhood"`` takes unbatched
input only and returns [n] per track, as official.

Deliberate differences from the official code, where that code breaks: with b > 1 videos the official
median/mean/median_on_queries scale factor is broadcast against the wrong axis (it raises or mixes
videos); here it is computed per video. The official local-neighbourhood path fails when
``get_trackwise_metrics`` is False; here it then returns the video's totals over all neighbourhoods, [1].
The official per-trajectory path fails for unbatched input with [n, 3] query points (it needs [1, n, 3]);
both are accepted here. Wherever the official code runs, the results agree with it exactly.
"""

from __future__ import annotations

import warnings

import numpy as np

from gsdit.errors import InputError
from gsdit.eval.tapvid import THRESHOLDS, _as_bool, query_frame_indices

__all__ = [
    "SCALINGS",
    "ORDERS",
    "PIXEL_TO_FIXED_METRIC_THRESH",
    "compute_tapvid3d_metrics",
]

SCALINGS: tuple[str, ...] = (
    "median",
    "mean",
    "none",
    "median_on_queries",
    "per_trajectory",
    "local_neighborhood",
    "reproduce_2d",
)
ORDERS: tuple[str, ...] = ("n t", "t n", "b n t", "b t n")

PIXEL_TO_FIXED_METRIC_THRESH: dict[int, float] = {1: 0.01, 2: 0.04, 4: 0.16, 8: 0.64, 16: 2.56}
"""Fixed radii in metres that replace the depth-adaptive ones with ``use_fixed_metric_threshold``."""

_NORM_EPS2 = 1e-12  # squared-norm floor of the median/mean scaling (norm floor 1e-6)
_DEPTH_EPS = 1e-12  # depth floor of the per-trajectory scaling


def _to_bnt(x: np.ndarray, order: str, name: str, extra: int) -> np.ndarray:
    """Reorder an array given in ``order`` (plus ``extra`` trailing axes) to [b, n, t, ...]."""
    want = len(order.split()) + extra
    if x.ndim != want:
        raise InputError(f"{name} must have {want} axes for order {order!r}, got shape {x.shape}")
    if order == "n t":
        return x[None]
    if order == "t n":
        return np.swapaxes(x, 0, 1)[None]
    if order == "b t n":
        return np.swapaxes(x, 1, 2)
    return x


def _point_norms(xyz: np.ndarray) -> np.ndarray:  # [..., 3] -> [...]
    return np.sqrt(np.maximum(_NORM_EPS2, np.sum(np.square(xyz), axis=-1)))


def _scale_factor(
    scaling: str,
    gt_occ: np.ndarray,  # [b, n, t]
    gt_xyz: np.ndarray,  # [b, n, t, 3]
    pred_occ: np.ndarray,  # [b, n, t]
    pred_xyz: np.ndarray,  # [b, n, t, 3]
    query_t: np.ndarray | None,  # [b, n] int
) -> np.ndarray | float:  # broadcastable to [b, n, t, 1]
    """The factor s of p̂ ← s·p̂ for each scaling mode (module docstring)."""
    if scaling == "none":
        return 1.0
    if scaling == "reproduce_2d":
        return gt_xyz[..., 2:] / pred_xyz[..., 2:]
    if scaling in ("per_trajectory", "local_neighborhood"):
        assert query_t is not None
        at_query = query_t[..., None]  # [b, n, 1]
        z_gt = np.maximum(np.take_along_axis(gt_xyz[..., 2], at_query, axis=-1), _DEPTH_EPS)
        z_pred = np.maximum(np.take_along_axis(pred_xyz[..., 2], at_query, axis=-1), _DEPTH_EPS)
        return (z_gt / z_pred)[..., None]  # [b, n, 1, 1]
    # Global (per-video) factors from the points visible in both ground truth and prediction.
    both_visible = ~(gt_occ | pred_occ)
    gt_norm = np.where(both_visible, _point_norms(gt_xyz), np.nan)  # [b, n, t]
    pred_norm = np.where(both_visible, _point_norms(pred_xyz), np.nan)
    if scaling == "median_on_queries":
        assert query_t is not None
        at_query = query_t[..., None]
        gt_norm = np.take_along_axis(gt_norm, at_query, axis=-1)  # [b, n, 1]
        pred_norm = np.take_along_axis(pred_norm, at_query, axis=-1)
    reduce = np.nanmean if scaling == "mean" else np.nanmedian
    with warnings.catch_warnings():  # a video with no such point gets NaN, as official
        warnings.simplefilter("ignore", RuntimeWarning)
        s = reduce(gt_norm, axis=(1, 2)) / reduce(pred_norm, axis=(1, 2))  # [b]
    return s[:, None, None, None]


def _gather_neighbourhoods(
    gt_occ: np.ndarray,  # [n, t]
    gt_xyz: np.ndarray,  # [n, t, 3]
    pred_occ: np.ndarray,  # [n, t]
    pred_xyz: np.ndarray,  # [n, t, 3]
    radius: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:  # [n, L], [n, L, 3], ..., [n, L]
    """Row i: every (track j, frame s) whose gt point lies within ``radius`` of gt track i at frame s.

    Rows are padded to the longest one L (padding: zeros, not occluded, weight 0). The weight of row i's
    entries is (#visible frames of track i) / max(1, #visible entries of row i).
    """
    n, t = gt_occ.shape
    members = [
        np.flatnonzero(np.sum(np.square(gt_xyz - gt_xyz[i]), axis=-1) < radius * radius) for i in range(n)
    ]
    width = max((len(m) for m in members), default=0)
    index = np.zeros((n, width), dtype=np.int64)
    valid = np.zeros((n, width), dtype=bool)
    for i, m in enumerate(members):
        index[i, : len(m)] = m
        valid[i, : len(m)] = True

    def take(a: np.ndarray) -> np.ndarray:
        got = a.reshape(n * t, *a.shape[2:])[index]
        mask = valid.reshape(valid.shape + (1,) * (got.ndim - 2))
        return np.where(mask, got, np.zeros((), dtype=a.dtype))

    g_occ, g_xyz, p_occ, p_xyz = take(gt_occ), take(gt_xyz), take(pred_occ), take(pred_xyz)
    own_visible = np.sum(~gt_occ, axis=1, keepdims=True)  # [n, 1]
    row_visible = np.sum(~g_occ & valid, axis=1, keepdims=True)
    weights = valid * (own_visible / np.maximum(1, row_visible))
    return g_occ, g_xyz, p_occ, p_xyz, weights


def _weighted_metrics(
    gt_occ: np.ndarray,  # [..., m]
    gt_xyz: np.ndarray,  # [..., m, 3]
    pred_occ: np.ndarray,  # [..., m]
    pred_xyz: np.ndarray,  # [..., m, 3] (already rescaled)
    weights: np.ndarray,  # [..., m]
    metres_per_pixel: np.ndarray | None,  # [..., m] z_gt / f, or None for the fixed radii
    axes: tuple[int, ...],
) -> dict[str, np.ndarray]:
    gt_visible, pred_visible = ~gt_occ, ~pred_occ

    def wsum(x: np.ndarray) -> np.ndarray:
        return np.sum(x * weights, axis=axes)

    num_gt_visible = wsum(gt_visible)
    sq_error = np.sum(np.square(pred_xyz - gt_xyz), axis=-1)
    metrics: dict[str, np.ndarray] = {}
    pts_within, jaccards = [], []
    with np.errstate(invalid="ignore", divide="ignore"):
        metrics["occlusion_accuracy"] = wsum(gt_occ == pred_occ) / np.sum(weights, axis=axes)
        for delta in THRESHOLDS:
            if metres_per_pixel is None:
                radius = PIXEL_TO_FIXED_METRIC_THRESH[delta]
            else:
                radius = delta * metres_per_pixel
            hit = (sq_error < np.square(radius)) & gt_visible
            frac = wsum(hit) / num_gt_visible
            jac = wsum(hit & pred_visible) / (num_gt_visible + wsum(pred_visible & ~hit))
            metrics[f"pts_within_{delta}"] = frac
            metrics[f"jaccard_{delta}"] = jac
            pts_within.append(frac)
            jaccards.append(jac)
    metrics["average_jaccard"] = np.mean(np.stack(jaccards), axis=0)
    metrics["average_pts_within_thresh"] = np.mean(np.stack(pts_within), axis=0)
    return metrics


def compute_tapvid3d_metrics(
    gt_occluded: np.ndarray,  # [n, t] / [t, n] / [b, n, t] / [b, t, n] as `order` says; True = occluded
    gt_tracks: np.ndarray,  # the same axes + [3] (x, y, z) metres, camera frame
    pred_occluded: np.ndarray,  # like gt_occluded
    pred_tracks: np.ndarray,  # like gt_tracks
    intrinsics_params: np.ndarray,  # [4] or [b, 4] (fx, fy, cx, cy) at the evaluation resolution
    get_trackwise_metrics: bool = False,
    scaling: str = "median",
    query_points: np.ndarray | None = None,  # [n, 3] or [b, n, 3] (t, y, x)
    use_fixed_metric_threshold: bool = False,
    local_neighborhood_thresh: float | None = 0.05,
    order: str = "n t",
) -> dict[str, np.ndarray]:  # each [b] ([b, n] trackwise; [n] for local_neighborhood trackwise)
    """TAPVid-3D metrics of each video (or track), as the official TAPVid-3D evaluation computes them.

    ``query_points`` (t, y, x) are needed by the ``per_trajectory``, ``local_neighborhood`` and
    ``median_on_queries`` scalings (only their t is used); the official evaluation passes
    ``queries_xyt[..., ::-1]``. Keys: ``occlusion_accuracy``, ``pts_within_{δ}``, ``jaccard_{δ}``,
    ``average_jaccard`` (3D-AJ), ``average_pts_within_thresh`` (APD).
    """
    # 1. Validate and bring every array to [b, n, t(, 3)].
    if order not in ORDERS:
        raise InputError(f"order must be one of {ORDERS}, got {order!r}")
    if scaling not in SCALINGS:
        raise InputError(f"scaling must be one of {SCALINGS}, got {scaling!r}")
    batched = len(order.split()) == 3
    if scaling == "local_neighborhood" and batched:
        raise InputError(
            f"scaling 'local_neighborhood' takes unbatched input ('n t' or 't n'), got {order!r}"
        )
    gt_occ = _to_bnt(_as_bool("gt_occluded", gt_occluded), order, "gt_occluded", 0)
    pred_occ = _to_bnt(_as_bool("pred_occluded", pred_occluded), order, "pred_occluded", 0)
    gt_xyz = _to_bnt(np.asarray(gt_tracks, dtype=np.float64), order, "gt_tracks", 1)
    pred_xyz = _to_bnt(np.asarray(pred_tracks, dtype=np.float64), order, "pred_tracks", 1)
    if gt_xyz.shape[-1] != 3:
        raise InputError(f"gt_tracks must end in an (x, y, z) axis of 3, got shape {np.shape(gt_tracks)}")
    if pred_xyz.shape != gt_xyz.shape:
        raise InputError(
            f"pred_tracks shape {np.shape(pred_tracks)} differs from gt_tracks {np.shape(gt_tracks)}"
        )
    b, n, t, _ = gt_xyz.shape
    for name, occ, raw in (("gt_occluded", gt_occ, gt_occluded), ("pred_occluded", pred_occ, pred_occluded)):
        if occ.shape != (b, n, t):
            raise InputError(f"{name} shape {np.shape(raw)} does not match the tracks {np.shape(gt_tracks)}")

    intrinsics = np.asarray(intrinsics_params, dtype=np.float64)
    if intrinsics.shape not in ((4,), (1, 4), (b, 4)):
        raise InputError(
            f"intrinsics_params must be [4] or [{b}, 4] (fx, fy, cx, cy), got {intrinsics.shape}"
        )
    focal = np.sqrt(intrinsics[..., 0] * intrinsics[..., 1]) * np.ones(b)  # [b] mean focal length

    query_t = None
    if scaling in ("per_trajectory", "local_neighborhood", "median_on_queries"):
        if query_points is None:
            raise InputError(f"scaling {scaling!r} needs query_points [n, 3] (t, y, x)")
        qp = np.asarray(query_points, dtype=np.float64)
        if not batched and qp.ndim == 2:
            qp = qp[None]  # [n, 3] -> [1, n, 3]; [1, n, 3] is accepted as well
        if qp.shape != (b, n, 3):
            expected = (b, n, 3) if batched else (n, 3)
            raise InputError(f"query_points must be {expected} (t, y, x), got {np.shape(query_points)}")
        query_t = query_frame_indices(qp, t)  # [b, n]

    # 2. Rescale the prediction: p̂ <- s p̂.
    with np.errstate(invalid="ignore", divide="ignore"):
        s = _scale_factor(scaling, gt_occ, gt_xyz, pred_occ, pred_xyz, query_t)

    # 3. Weighted counts, per video / per track or per local neighbourhood.
    if scaling == "local_neighborhood":
        if local_neighborhood_thresh is None:
            raise InputError("scaling 'local_neighborhood' needs local_neighborhood_thresh (metres)")
        g_occ, g_xyz, p_occ, p_xyz, weights = _gather_neighbourhoods(
            gt_occ[0], gt_xyz[0], pred_occ[0], pred_xyz[0], float(local_neighborhood_thresh)
        )
        with np.errstate(invalid="ignore", over="ignore"):
            p_xyz = p_xyz * s[0]  # row i scaled by track i's factor, [n, 1, 1]
        mpp = None if use_fixed_metric_threshold else g_xyz[..., 2] / focal[0]
        axes = (-1,) if get_trackwise_metrics else (-2, -1)
        metrics = _weighted_metrics(g_occ, g_xyz, p_occ, p_xyz, weights, mpp, axes)
        if not get_trackwise_metrics:
            metrics = {k: np.reshape(v, (1,)) for k, v in metrics.items()}
        return metrics

    with np.errstate(invalid="ignore", over="ignore"):
        pred_xyz = pred_xyz * s
    mpp = None if use_fixed_metric_threshold else gt_xyz[..., 2] / focal[:, None, None]
    axes = (2,) if get_trackwise_metrics else (1, 2)
    return _weighted_metrics(gt_occ, gt_xyz, pred_occ, pred_xyz, np.ones((b, n, t)), mpp, axes)
