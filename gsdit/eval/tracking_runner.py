"""The tracking benchmark: each video's TAP-Vid / TAPVid-3D metrics and the runner over a data source.

Positions are rastered to 256×256 as the official evaluation does
(:func:`gsdit.eval.tapvid.continuous_to_raster`) and the 2D metrics use TAP-Vid's ``"first"`` mode
(frames after the query frame count). The 3D metrics compare camera-frame points x = z K⁻¹(u, v, 1) of
prediction and ground truth with TAPVid-3D's depth-adaptive thresholds at the evaluation resolution
(short side 256) and ``scaling="median"`` by default; every frame counts. Trackers given metric depth are
also scored without any rescaling (``tapvid3d_unscaled``): the median rescaling of a metric prediction
can cost more than it corrects (a 2 % scale change moves a point at 2.5 m by 5 cm, beyond the 1–4 px
radii). The benchmark numbers are means over videos. The videos themselves: :mod:`gsdit.eval.videos`.
"""

from __future__ import annotations

import logging
import time
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from gsdit.camera.intrinsics import unproject
from gsdit.core.seeds import (
    BENCHMARK_SYNTH_FRAMES,
    BENCHMARK_SYNTH_SIZE,
    EVAL_NUM_QUERIES,
    EVAL_QUERY_SEED,
    EVAL_RASTER_HW,
    RGBD_CLIP_FRAMES,
)
from gsdit.errors import InputError, MethodUnavailable
from gsdit.eval.report import GROUPS, TrackingReport, VideoScores
from gsdit.eval.rgbd_gt import RGBD_TOL_ABS, RGBD_TOL_REL
from gsdit.eval.tapvid import THRESHOLDS, compute_tapvid_metrics, continuous_to_raster
from gsdit.eval.tapvid3d import SCALINGS, compute_tapvid3d_metrics
from gsdit.eval.videos import (
    EvalVideo,
    check_rgbd_folder,
    check_synth_shape,
    rgbd_videos,
    synth_seeds,
    synth_videos,
    tapvid3d_files,
    tapvid3d_videos,
    tapvid_videos,
)
from gsdit.tracking.api import available_methods, track_queries

__all__ = ["TRACKING_DATA", "TRACKING_SCALINGS", "evaluate_video", "eval_tracking"]

logger = logging.getLogger(__name__)

TRACKING_DATA = ("synth", "rgbd", "tapvid", "tapvid3d")
TRACKING_SCALINGS = tuple(s for s in SCALINGS if s != "local_neighborhood")
"""``--scaling`` values: the official global ones (local neighbourhood scaling needs extra inputs)."""


def _floats(d: dict[str, np.ndarray]) -> dict[str, float]:
    return {k: float(np.asarray(v).reshape(-1)[0]) for k, v in d.items()}


def evaluate_video(
    video: EvalVideo,
    method: str,
    scaling: str = "median",
    **options: Any,
) -> VideoScores:
    """Track ``video``'s queries with ``method`` and score them: one dict of metrics per :data:`GROUPS`."""
    t0 = time.perf_counter()
    pred = track_queries(video.frames, video.depth, video.K, video.query_t, video.query_xy, method, **options)
    seconds = time.perf_counter() - t0
    T, H, W = video.frames.shape[:3]
    metrics: dict[str, dict[str, float]] = {}
    pred_occ = ~pred.visible
    # 1. 2D TAP-Vid metrics on the 256×256 raster.
    if video.gt_xy is not None:
        pred_r = continuous_to_raster(pred.xy, image_hw=(H, W), raster_hw=EVAL_RASTER_HW)
        if video.raster is not None:
            qp, gt_r = video.raster["query_points"], video.raster["target_points"]
        else:
            gt_r = continuous_to_raster(video.gt_xy, image_hw=(H, W), raster_hw=EVAL_RASTER_HW)
            qr = continuous_to_raster(video.query_xy, image_hw=(H, W), raster_hw=EVAL_RASTER_HW)
            qp = np.stack([video.query_t.astype(np.float64), qr[:, 1], qr[:, 0]], axis=-1)
        m = compute_tapvid_metrics(
            qp[None],
            ~video.gt_visible[None],
            np.nan_to_num(gt_r)[None],
            pred_occ[None],
            pred_r[None],
            video.query_mode,
        )
        metrics["tapvid"] = _floats(m)
    # 2. 3D TAPVid-3D metrics on camera-frame points.
    if video.gt_xyz is not None:
        pred_xyz = unproject(pred.xy.astype(np.float64), pred.depth.astype(np.float64), video.K)
        qp = np.stack([video.query_t.astype(np.float64), video.query_xy[:, 1], video.query_xy[:, 0]], -1)
        # The official median scaling, and (for metric-depth inputs) no scaling at all: a 2 % global
        # scale change already moves points at 2.5 m by more than the 1–4 px radii.
        for key, mode in (("tapvid3d", scaling), ("tapvid3d_unscaled", "none")):
            if key == "tapvid3d_unscaled" and (scaling == "none" or video.depth is None):
                continue
            m = compute_tapvid3d_metrics(
                gt_occluded=~video.gt_visible,
                gt_tracks=np.nan_to_num(video.gt_xyz),
                pred_occluded=pred_occ,
                pred_tracks=np.nan_to_num(pred_xyz),
                intrinsics_params=video.intrinsics_3d,
                scaling=mode,
                query_points=qp,
                order="n t",
            )
            metrics[key] = _floats(m)
    return VideoScores(
        name=video.name,
        num_queries=int(len(video.query_t)),
        frames=int(T),
        size=[int(H), int(W)],
        track_seconds=seconds,
        metrics=metrics,
        meta=dict(video.meta),
    )


def _mean_metrics(videos: list[VideoScores], group: str) -> dict[str, float] | None:
    """Mean over videos of each metric (videos where it is NaN, e.g. nothing visible, are left out)."""
    rows = [v.metrics[group] for v in videos if group in v.metrics]
    if not rows:
        return None
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN columns give NaN
        return {k: float(np.nanmean([r[k] for r in rows])) for k in rows[0]}


def _check_d3dpt_weights(weights: str | Path | None) -> None:
    """The d3dpt weights (given, or the shipped default) exist, before any video is rendered."""
    # d3dpt runs torch anyway; these modules import it, so they are imported only here.
    from gsdit.tracking.predictor import default_weights
    from gsdit.tracking.weights import weight_paths

    tensors, config = weight_paths(default_weights() if weights is None else weights)
    if weights is None and not tensors.is_file():
        raise MethodUnavailable(
            f"method 'd3dpt' needs trained weights; none at {tensors.with_suffix('')} (pass --weights PATH, "
            "or set GSDIT_WEIGHTS)"
        )
    if weights is not None and not (tensors.is_file() and config.is_file()):
        raise InputError(f"--weights {weights}: no weights there (needs {tensors} and {config})")


def _check_options(method, data, path, num_videos, num_queries, scaling, frames, size, options) -> None:
    """Every argument of :func:`eval_tracking`, before any video is read or rendered."""
    methods = available_methods()
    if method not in methods:
        raise InputError(f"unknown --method {method!r}; choose one of {', '.join(methods)}")
    if data not in TRACKING_DATA:
        raise InputError(f"--data must be one of {', '.join(TRACKING_DATA)}, got {data!r}")
    if scaling not in TRACKING_SCALINGS:
        raise InputError(f"--scaling must be one of {', '.join(TRACKING_SCALINGS)}, got {scaling!r}")
    if int(num_queries) < 1:
        raise InputError(f"--queries must be >= 1, got {num_queries}")
    if num_videos is not None and int(num_videos) < 1:
        raise InputError(f"--videos must be >= 1, got {num_videos}")
    weights = options.get("weights")
    if weights is not None and method != "d3dpt":
        raise InputError(f"--weights is for --method d3dpt, not {method!r}")
    if method == "d3dpt":
        _check_d3dpt_weights(weights)
    if data == "synth":
        if path is not None:
            raise InputError("--data synth takes no PATH (it renders the held-out seeds)")
        check_synth_shape(frames, size)
        synth_seeds(num_videos)
    elif data == "rgbd":
        check_rgbd_folder(path)
    elif path is None:
        what = "a TAP-Vid pickle" if data == "tapvid" else "a TAPVid-3D npz file or folder"
        raise InputError(f"--data {data} needs PATH ({what})")
    elif data == "tapvid" and not Path(path).is_file():
        raise InputError(f"TAP-Vid pickle not found: {path}")
    elif data == "tapvid3d":
        tapvid3d_files(path)


def eval_tracking(
    method: str,
    data: str,
    path: str | Path | None = None,
    num_videos: int | None = None,
    num_queries: int = EVAL_NUM_QUERIES,
    scaling: str = "median",
    progress: Any | None = None,  # rich Progress
    frames: int = BENCHMARK_SYNTH_FRAMES,
    size: int = BENCHMARK_SYNTH_SIZE,
    **options: Any,
) -> TrackingReport:
    """Run ``method`` on a benchmark and return the report (see :meth:`TrackingReport.write`).

    ``frames`` and ``size`` set the synthetic videos (the benchmark uses the defaults); ``options`` go to
    the tracker. Every argument is checked before any video is read or rendered.
    """
    _check_options(method, data, path, num_videos, num_queries, scaling, frames, size, options)
    t0 = time.perf_counter()
    protocol: dict[str, Any] = {
        "raster_hw": list(EVAL_RASTER_HW),
        "thresholds_px": list(THRESHOLDS),
        "scaling_3d": scaling,
    }
    total = None
    if data == "synth":
        seeds = synth_seeds(num_videos)
        videos = synth_videos(seeds, frames=frames, size=size, num_queries=num_queries)
        total = len(seeds)
        protocol.update(
            seeds=list(seeds),
            frames=frames,
            size=size,
            query_frame=0,
            query_mode="first",
            num_queries=num_queries,
            query_seed=EVAL_QUERY_SEED,
        )
    elif data == "rgbd":
        videos = rgbd_videos(path, num_clips=num_videos, num_queries=num_queries)
        protocol.update(
            path=str(check_rgbd_folder(path)),
            clip_frames=RGBD_CLIP_FRAMES,
            query_frame="first frame of each clip",
            query_mode="first",
            num_queries=num_queries,
            query_seed=EVAL_QUERY_SEED,
            depth_tolerance_m=f"{RGBD_TOL_ABS} + {RGBD_TOL_REL} * z",
            no_depth_rule="target without sensor depth -> occluded",
        )
    elif data == "tapvid":
        videos = tapvid_videos(path)
        protocol.update(path=str(path), query_mode="first", depth="none (constant 1 m)")
    else:
        videos = tapvid3d_videos(path)
        protocol.update(path=str(path), depth="none (constant 1 m)")
    task = progress.add_task(f"track {data} ({method})", total=total) if progress is not None else None
    rows: list[VideoScores] = []
    for i, video in enumerate(videos):
        if num_videos is not None and i >= num_videos:
            break
        rows.append(evaluate_video(video, method, scaling=scaling, **options))
        logger.debug("%s: %s", video.name, {g: m.get("average_jaccard") for g, m in rows[-1].metrics.items()})
        if task is not None:
            progress.advance(task)
    if not rows:
        raise InputError(f"no videos to evaluate in --data {data}")
    metrics = {g: m for g in GROUPS if (m := _mean_metrics(rows, g)) is not None}
    return TrackingReport(
        method=method,
        data=data,
        protocol=protocol,
        metrics=metrics,
        videos=rows,
        seconds=time.perf_counter() - t0,
        track_seconds=float(sum(r.track_seconds for r in rows)),
    )
