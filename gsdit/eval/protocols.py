"""Benchmark runners: point tracking (TAP-Vid / TAPVid-3D metrics) and novel-view synthesis (arcball).

Tracking (:func:`eval_tracking`), per data source:

- ``synth``: the held-out synthetic set (:data:`~gsdit.core.seeds.BENCHMARK_SYNTH_SEEDS`, scenes of
  :func:`gsdit.synth.dataset.sequence_scene`, 24 frames at 256²) with exact dense ground truth
  (:func:`gsdit.synth.groundtruth.dense_tracks`) from query frame 0.
- ``rgbd``: the posed RGB-D recording, cut into consecutive clips of
  :data:`~gsdit.core.seeds.RGBD_CLIP_FRAMES` frames, ground truth from depth and poses
  (:func:`gsdit.eval.rgbd_gt.rgbd_tracks`) from each clip's first frame.
- ``tapvid PATH``: a TAP-Vid pickle, read as the official evaluation reads it (256×256, "first" queries);
  2D metrics only. The baselines get no depth (a constant 1 m).
- ``tapvid3d PATH``: a TAPVid-3D npz file or a folder of them; 3D metrics with the official median
  scaling. TAPVid-3D ships no depth maps, so the baselines get a constant 1 m (median scaling then sets
  the global scale, as the official protocol allows for monocular methods).

For dense ground truth the queries are a fixed random subset of :data:`EVAL_NUM_QUERIES` query-frame
pixels per video (those with a surface / with sensor depth), drawn with
``default_rng((EVAL_QUERY_SEED, video seed))``; every query is at the query frame, so the 2D metrics use
TAP-Vid's ``"first"`` mode (frames after the query frame count). Positions are rastered to 256×256 as
the official evaluation does (:func:`gsdit.eval.tapvid.continuous_to_raster`). The 3D metrics compare
camera-frame points x = z K⁻¹(u, v, 1) of prediction and ground truth with TAPVid-3D's depth-adaptive
thresholds at the evaluation resolution (short side 256) and ``scaling="median"`` by default; every frame
counts. Trackers given metric depth are also scored without any rescaling (``tapvid3d_unscaled``): the
median rescaling of a metric prediction can cost more than it corrects (a 2 % scale change moves a point
at 2.5 m by 5 cm, beyond the 1–4 px radii). The benchmark numbers are means over videos.

Novel view (:func:`eval_novel_view`):

- ``synth``: the paper's arcball protocol — for each held-out scene the pseudo 4D Gaussian field
  (per-frame depth lifting by default, or dense tracks) is rendered along ``arcball:DIR:30`` for the 8
  directions; the last frame (camera back at the identity) is compared with the original last frame
  (PSNR / SSIM / LPIPS). Our scenes also have true novel views — ``render_scene`` with camera
  c2w_src(t) · offset(t) at time t — so every frame is scored as well, over the whole image and inside /
  outside the render's coverage mask (alpha ≥ 0.5).
- ``rgbd``: frame 0 lifted with its sensor depth (:func:`gsdit.field.from_reference_frame`) and rendered
  into the real cameras of the recording (a global trajectory of the clip's poses); each real frame is
  the ground truth.

LPIPS is reported only when the ``lpips`` package and its weights are present; otherwise the report says
``"unavailable"`` with the reason, never a stand-in number.
"""

from __future__ import annotations

import json
import logging
import math
import time
import warnings
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from gsdit.camera.intrinsics import unproject
from gsdit.core.seeds import (
    BENCHMARK_SYNTH_FRAMES,
    BENCHMARK_SYNTH_SEEDS,
    BENCHMARK_SYNTH_SIZE,
    EVAL_NUM_QUERIES,
    EVAL_QUERY_SEED,
    EVAL_RASTER_HW,
    EVAL_SEEDS,
    RGBD_CLIP_FRAMES,
)
from gsdit.errors import InputError
from gsdit.eval.tapvid import THRESHOLDS, compute_tapvid_metrics, continuous_to_raster
from gsdit.eval.tapvid3d import compute_tapvid3d_metrics
from gsdit.utils.jsonable import jsonable

__all__ = [
    "TRACKING_DATA",
    "NOVEL_VIEW_DATA",
    "EvalVideo",
    "default_rgbd_path",
    "sample_dense_queries",
    "synth_videos",
    "rgbd_videos",
    "tapvid_videos",
    "tapvid3d_videos",
    "evaluate_video",
    "eval_tracking",
    "eval_novel_view",
    "write_report",
    "tracking_table",
    "novel_view_table",
    "plot_tracking",
    "plot_novel_view",
]

logger = logging.getLogger(__name__)

TRACKING_DATA = ("synth", "rgbd", "tapvid", "tapvid3d")
NOVEL_VIEW_DATA = ("synth", "rgbd")
SUMMARY_KEYS = ("average_jaccard", "average_pts_within_thresh", "occlusion_accuracy")
GROUPS = ("tapvid", "tapvid3d", "tapvid3d_unscaled")
"""Metric groups of a tracking report: 2D TAP-Vid, 3D TAPVid-3D (``--scaling``, default median) and 3D
without any rescaling (only when the tracker was given depth)."""
COVERAGE_THRESHOLD = 0.5


# ---------------------------------------------------------------------------------------------------------
# Evaluation videos
# ---------------------------------------------------------------------------------------------------------


@dataclass
class EvalVideo:
    """One benchmark video with sparse ground-truth queries (continuous pixels, track-major)."""

    name: str
    frames: np.ndarray  # [T, H, W, 3] uint8
    depth: np.ndarray | None  # [T, H, W] float32 metres (None: no depth for the tracker)
    K: np.ndarray  # [3, 3]
    query_t: np.ndarray  # [N] int
    query_xy: np.ndarray  # [N, 2] continuous pixels in the query frame
    gt_xy: np.ndarray | None  # [N, T, 2] continuous pixels (None: no 2D ground truth)
    gt_visible: np.ndarray  # [N, T] bool
    gt_xyz: np.ndarray | None = None  # [N, T, 3] camera-t metres (None: no 3D ground truth)
    intrinsics_3d: np.ndarray | None = None  # [4] (fx, fy, cx, cy) at the 3D evaluation resolution
    query_mode: str = "first"
    raster: dict[str, np.ndarray] | None = None  # official raster arrays (TAP-Vid readers), if given
    meta: dict[str, Any] = field(default_factory=dict)


def default_rgbd_path() -> Path:
    """``../shared/data/rgbd-7scenes`` beside the repository (the project's real test data)."""
    return Path(__file__).resolve().parents[3] / "shared" / "data" / "rgbd-7scenes"


def sample_dense_queries(
    valid: np.ndarray,  # [H, W] bool: query-frame pixels that may be queried
    num: int,
    seed: int,
) -> np.ndarray:  # [N, 2] int (row, column), N = min(num, valid.sum()), in raster order
    """A fixed random subset of query pixels: ``default_rng((EVAL_QUERY_SEED, seed))`` without replacement."""
    flat = np.flatnonzero(np.asarray(valid).reshape(-1))
    if flat.size == 0:
        raise InputError("no valid query pixel in the query frame")
    rng = np.random.default_rng((EVAL_QUERY_SEED, int(seed)))
    pick = np.sort(rng.choice(flat, size=min(int(num), flat.size), replace=False))
    W = valid.shape[1]
    return np.stack([pick // W, pick % W], axis=-1)


def _synth_seeds(num_videos: int | None) -> tuple[int, ...]:
    """The benchmark seeds, or the first ``num_videos`` held-out seeds."""
    if num_videos is None:
        return BENCHMARK_SYNTH_SEEDS
    if not 1 <= int(num_videos) <= len(EVAL_SEEDS):
        raise InputError(f"--videos must be in 1..{len(EVAL_SEEDS)} for synth, got {num_videos}")
    return tuple(EVAL_SEEDS[: int(num_videos)])


def _eval_intrinsics(K: np.ndarray, H: int, W: int) -> np.ndarray:  # [4] at TAPVid-3D's resolution
    from gsdit.eval.datasets import tapvid3d_eval_scale

    _, factor = tapvid3d_eval_scale(H, W)
    return np.array([K[0, 0], K[1, 1], K[0, 2], K[1, 2]], dtype=np.float64) * factor


def _dense_video(name, frames, depth, K, tracks, valid_q, num_queries, seed, meta) -> EvalVideo:
    """Sparse queries from dense ground truth (all at the tracks' query frame)."""
    from gsdit.synth.groundtruth import tapvid_arrays

    T, H, W = tracks.shape
    pix = sample_dense_queries(valid_q, num_queries, seed)
    arr = tapvid_arrays(tracks, pix, raster_hw=None)
    q = tracks.query_frame
    gt_xy = tracks.xy[:, pix[:, 0], pix[:, 1]].astype(np.float64).transpose(1, 0, 2)
    return EvalVideo(
        name=name,
        frames=frames,
        depth=depth,
        K=np.asarray(K, np.float64),
        query_t=np.full(len(pix), q, np.int64),
        query_xy=pix[:, ::-1].astype(np.float64) + 0.5,
        gt_xy=gt_xy,
        gt_visible=~arr["occluded"],
        gt_xyz=arr["tracks_xyz"],
        intrinsics_3d=_eval_intrinsics(np.asarray(K), H, W),
        query_mode="first",
        meta=meta,
    )


def synth_videos(
    seeds: tuple[int, ...] = BENCHMARK_SYNTH_SEEDS,
    frames: int = BENCHMARK_SYNTH_FRAMES,
    size: int = BENCHMARK_SYNTH_SIZE,
    num_queries: int = EVAL_NUM_QUERIES,
    query_frame: int = 0,
) -> Iterator[EvalVideo]:
    """The held-out synthetic videos with exact dense ground truth (module docstring)."""
    from gsdit.synth.dataset import sequence_scene
    from gsdit.synth.groundtruth import dense_tracks
    from gsdit.synth.raycast import render_scene

    for seed in seeds:
        scene, _ = sequence_scene(int(seed), frames, size, size)
        render = render_scene(scene)
        gt = dense_tracks(scene, query_frame)
        valid = np.isfinite(gt.depth[query_frame])
        yield _dense_video(
            f"synth-{seed}",
            render.rgb,
            render.depth,
            render.K[0],
            gt,
            valid,
            num_queries,
            seed,
            {"seed": int(seed), "query_frame": query_frame},
        )


def rgbd_videos(
    path: str | Path | None = None,
    clip_frames: int = RGBD_CLIP_FRAMES,
    num_clips: int | None = None,
    num_queries: int = EVAL_NUM_QUERIES,
) -> Iterator[EvalVideo]:
    """Consecutive clips of a posed RGB-D folder, ground truth from depth and poses (module docstring)."""
    from gsdit.eval.rgbd_gt import rgbd_tracks
    from gsdit.io.rgbd import load_rgbd_folder

    p = default_rgbd_path() if path is None else Path(path)
    if not p.is_dir():
        raise InputError(f"RGB-D folder not found: {p} (pass the 7-Scenes folder as PATH)")
    clip = load_rgbd_folder(p)
    if clip.c2w is None or clip.depth is None:
        raise InputError(f"{p}: RGB-D evaluation needs depth and *.pose.txt poses")
    if clip_frames < 2:
        raise InputError(f"clip length must be >= 2 frames, got {clip_frames}")
    starts = list(range(0, clip.num_frames - clip_frames + 1, clip_frames))
    if not starts:
        raise InputError(f"{p} has {clip.num_frames} frames, fewer than one clip of {clip_frames}")
    if num_clips is not None:
        starts = starts[:num_clips]
    for s in starts:
        sl = slice(s, s + clip_frames)
        gt = rgbd_tracks(clip.depth[sl], clip.K, clip.c2w[sl], query_frame=0)
        yield _dense_video(
            f"{clip.name}-{s:04d}",
            clip.frames[sl],
            clip.depth[sl],
            clip.K,
            gt.tracks,
            gt.query_valid,
            num_queries,
            s,
            {"start": s, "frames": clip_frames, "evaluable_fraction": float(gt.evaluable.mean())},
        )


def _default_K(H: int, W: int) -> np.ndarray:
    from gsdit.camera import default_K

    return default_K(W, H)


def tapvid_videos(path: str | Path) -> Iterator[EvalVideo]:
    """A TAP-Vid pickle at 256×256 with "first" queries, as the official evaluation reads it."""
    from gsdit.eval.datasets import iter_tapvid_pickle

    for s in iter_tapvid_pickle(path, query_mode="first"):
        frames = s["frames"]
        H, W = frames.shape[1:3]
        yield EvalVideo(
            name=s["name"],
            frames=frames,
            depth=None,
            K=_default_K(H, W),
            query_t=s["query_t"],
            query_xy=s["query_xy"],
            gt_xy=s["target_xy"],
            gt_visible=~s["occluded"][0],
            query_mode="first",
            raster={"query_points": s["query_points"][0], "target_points": s["target_points"][0]},
        )


def tapvid3d_videos(path: str | Path) -> Iterator[EvalVideo]:
    """TAPVid-3D npz files (one file or a folder of them); 3D ground truth only."""
    from gsdit.eval.datasets import load_tapvid3d_npz

    p = Path(path)
    files = sorted(p.glob("*.npz")) if p.is_dir() else [p]
    if not files or not files[0].exists():
        raise InputError(f"no TAPVid-3D npz file at {p}")
    for f in files:
        s = load_tapvid3d_npz(f)
        qx, qy, qt = s.queries_xyt[:, 0], s.queries_xyt[:, 1], s.queries_xyt[:, 2]
        yield EvalVideo(
            name=s.name,
            frames=s.frames,
            depth=None,
            K=s.K(),
            query_t=np.round(qt).astype(np.int64),
            query_xy=np.stack([qx, qy], -1),
            gt_xy=None,
            gt_visible=s.visibility.T,
            gt_xyz=s.tracks_xyz.transpose(1, 0, 2),
            intrinsics_3d=s.eval_intrinsics,
            query_mode="first",
        )


# ---------------------------------------------------------------------------------------------------------
# Metrics of one video
# ---------------------------------------------------------------------------------------------------------


def _floats(d: dict[str, np.ndarray]) -> dict[str, float]:
    return {k: float(np.asarray(v).reshape(-1)[0]) for k, v in d.items()}


def evaluate_video(
    video: EvalVideo,
    method: str,
    scaling: str = "median",
    **options: Any,
) -> dict[str, Any]:
    """Track ``video``'s queries with ``method`` and score them: one dict of metrics per :data:`GROUPS`."""
    from gsdit.tracking.api import track_queries

    t0 = time.perf_counter()
    pred = track_queries(video.frames, video.depth, video.K, video.query_t, video.query_xy, method, **options)
    seconds = time.perf_counter() - t0
    T, H, W = video.frames.shape[:3]
    out: dict[str, Any] = {
        "name": video.name,
        "num_queries": int(len(video.query_t)),
        "frames": int(T),
        "size": [int(H), int(W)],
        "track_seconds": seconds,
    }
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
        out["tapvid"] = _floats(m)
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
            out[key] = _floats(m)
    out.update(video.meta)
    return out


def _mean_metrics(videos: list[dict[str, Any]], group: str) -> dict[str, float] | None:
    """Mean over videos of each metric (videos where it is NaN, e.g. nothing visible, are left out)."""
    rows = [v[group] for v in videos if group in v]
    if not rows:
        return None
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN columns give NaN
        return {k: float(np.nanmean([r[k] for r in rows])) for k in rows[0]}


# ---------------------------------------------------------------------------------------------------------
# Tracking runner
# ---------------------------------------------------------------------------------------------------------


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
) -> dict[str, Any]:
    """Run ``method`` on a benchmark and return the report (JSON-ready; see :func:`write_report`).

    ``frames`` and ``size`` set the synthetic videos (the benchmark uses the defaults); ``options`` go to
    the tracker.
    """
    from gsdit.tracking.api import available_methods

    if method not in available_methods():
        raise InputError(f"unknown --method {method!r}; choose one of {', '.join(available_methods())}")
    if data not in TRACKING_DATA:
        raise InputError(f"--data must be one of {', '.join(TRACKING_DATA)}, got {data!r}")
    if num_queries < 1:
        raise InputError(f"--queries must be >= 1, got {num_queries}")
    t0 = time.perf_counter()
    protocol: dict[str, Any] = {
        "raster_hw": list(EVAL_RASTER_HW),
        "thresholds_px": list(THRESHOLDS),
        "scaling_3d": scaling,
    }
    total = None
    if data == "synth":
        if path is not None:
            raise InputError("--data synth takes no PATH (it renders the held-out seeds)")
        seeds = _synth_seeds(num_videos)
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
        from gsdit.eval.rgbd_gt import RGBD_TOL_ABS, RGBD_TOL_REL

        videos = rgbd_videos(path, num_clips=num_videos, num_queries=num_queries)
        protocol.update(
            path=str(default_rgbd_path() if path is None else path),
            clip_frames=RGBD_CLIP_FRAMES,
            query_frame="first frame of each clip",
            query_mode="first",
            num_queries=num_queries,
            query_seed=EVAL_QUERY_SEED,
            depth_tolerance_m=f"{RGBD_TOL_ABS} + {RGBD_TOL_REL} * z",
            no_depth_rule="target without sensor depth -> occluded",
        )
    elif data == "tapvid":
        if path is None:
            raise InputError("--data tapvid needs PATH (a TAP-Vid pickle)")
        videos = tapvid_videos(path)
        protocol.update(path=str(path), query_mode="first", depth="none (constant 1 m)")
    else:
        if path is None:
            raise InputError("--data tapvid3d needs PATH (a TAPVid-3D npz file or folder)")
        videos = tapvid3d_videos(path)
        protocol.update(path=str(path), depth="none (constant 1 m)")
    task = progress.add_task(f"track {data} ({method})", total=total) if progress is not None else None
    rows = []
    for i, video in enumerate(videos):
        if num_videos is not None and i >= num_videos:
            break
        rows.append(evaluate_video(video, method, scaling=scaling, **options))
        logger.debug(
            "%s: %s",
            video.name,
            {g: rows[-1][g].get("average_jaccard") for g in GROUPS if g in rows[-1]},
        )
        if task is not None:
            progress.advance(task)
    if not rows:
        raise InputError(f"no videos to evaluate in --data {data}")
    metrics = {g: m for g in GROUPS if (m := _mean_metrics(rows, g)) is not None}
    return {
        "format": "gsdit-eval-tracking",
        "version": 1,
        "method": method,
        "data": data,
        "protocol": protocol,
        "metrics": metrics,
        "videos": rows,
        "seconds": time.perf_counter() - t0,
        "track_seconds": float(sum(r["track_seconds"] for r in rows)),
    }


# ---------------------------------------------------------------------------------------------------------
# Novel-view runner
# ---------------------------------------------------------------------------------------------------------


def _lpips_or_reason(a: np.ndarray, b: np.ndarray) -> tuple[float | None, str | None]:
    from gsdit.eval.image import LPIPSUnavailable, lpips_distance

    try:
        return lpips_distance(a, b), None
    except LPIPSUnavailable as e:
        return None, str(e)


def _unavailable(reason: str | None) -> str:
    """The report's LPIPS status line: "unavailable: <why>"."""
    return "unavailable: " + (reason or "not computed").removeprefix("LPIPS unavailable: ")


def _ssim_parts(a: np.ndarray, b: np.ndarray, mask: np.ndarray) -> tuple[float, float, float]:
    """SSIM (scikit-image semantics, see :mod:`gsdit.eval.image`) over all, inside and outside ``mask``."""
    from gsdit.eval.image import SSIM_RADIUS, ssim_map

    s = ssim_map(a, b)
    r = SSIM_RADIUS
    interior = s[r:-r, r:-r].mean(axis=-1)
    m = mask[r:-r, r:-r]
    full = float(np.mean(np.mean(s[r:-r, r:-r], axis=(0, 1))))
    inside = float(interior[m].mean()) if m.any() else float("nan")
    outside = float(interior[~m].mean()) if (~m).any() else float("nan")
    return full, inside, outside


def _frame_scores(render: np.ndarray, gt: np.ndarray, alpha: np.ndarray) -> dict[str, float]:
    from gsdit.eval.image import psnr

    mask = alpha >= COVERAGE_THRESHOLD
    s_all, s_in, s_out = _ssim_parts(render, gt, mask)
    return {
        "psnr": psnr(render, gt),
        "psnr_covered": psnr(render, gt, mask) if mask.any() else float("nan"),
        "psnr_uncovered": psnr(render, gt, ~mask) if (~mask).any() else float("nan"),
        "ssim": s_all,
        "ssim_covered": s_in,
        "ssim_uncovered": s_out,
        "coverage": float(mask.mean()),
    }


def _finite_mean(values: list[float]) -> float:
    v = np.asarray([x for x in values if x is not None], dtype=np.float64)
    v = v[np.isfinite(v)]
    return float(v.mean()) if v.size else float("nan")


def _curves(per_frame: list[list[dict[str, float]]]) -> dict[str, list[float]]:
    """Mean over runs of every per-frame score: {key: [T]}."""
    keys = per_frame[0][0].keys()
    T = len(per_frame[0])
    return {k: [_finite_mean([run[t][k] for run in per_frame]) for t in range(T)] for k in keys}


def _synth_field(kind: str, tracks_method: str, render, scene, K):
    from gsdit.field import from_depth, from_tracks

    if kind == "depth":
        return from_depth(render.rgb, render.depth, K)
    if tracks_method == "gt":
        from gsdit.synth.groundtruth import dense_tracks

        tracks = dense_tracks(scene, 0)
    else:
        from gsdit.tracking.api import track

        tracks = track(render.rgb, render.depth, K, 0, method=tracks_method)
    return from_tracks(tracks, render.rgb, K=K)


def eval_novel_view(
    data: str = "synth",
    path: str | Path | None = None,
    num_videos: int | None = None,
    field: str = "depth",
    tracks_method: str = "gt",
    degrees: float = 30.0,
    rgbd_stride: int = 4,
    rgbd_frames: int | None = None,
    backend: str = "auto",
    progress: Any | None = None,
    frames: int = BENCHMARK_SYNTH_FRAMES,
    size: int = BENCHMARK_SYNTH_SIZE,
) -> dict[str, Any]:
    """Novel-view synthesis of the pseudo 4D Gaussian field against ground-truth views (module docstring).

    ``frames`` and ``size`` set the synthetic scenes (the benchmark uses the defaults).
    """
    if data not in NOVEL_VIEW_DATA:
        raise InputError(f"--data must be one of {', '.join(NOVEL_VIEW_DATA)}, got {data!r}")
    if field not in ("depth", "tracks"):
        raise InputError(f"--field must be 'depth' or 'tracks', got {field!r}")
    if data == "synth":
        return _novel_view_synth(num_videos, field, tracks_method, degrees, backend, progress, frames, size)
    return _novel_view_rgbd(path, rgbd_stride, rgbd_frames, backend, progress)


def _novel_view_synth(
    num_videos, field_kind, tracks_method, degrees, backend, progress, T: int, S: int
) -> dict[str, Any]:
    from gsdit.camera import ARCBALL_DIRECTIONS, arcball
    from gsdit.field import render_field
    from gsdit.synth.dataset import sequence_scene
    from gsdit.synth.raycast import render_scene

    t0 = time.perf_counter()
    seeds = _synth_seeds(num_videos)
    if T < 2 or S < 16:
        raise InputError(f"synthetic scenes need >= 2 frames of >= 16 px, got {T} frames of {S} px")
    task = None
    if progress is not None:
        task = progress.add_task("novel view (synth)", total=len(seeds) * len(ARCBALL_DIRECTIONS))
    runs: list[dict[str, Any]] = []
    per_frame_all: list[list[dict[str, float]]] = []
    lpips_reason = None
    for seed in seeds:
        scene, _ = sequence_scene(int(seed), T, S, S)
        src = render_scene(scene)
        K = src.K[0]
        fld = _synth_field(field_kind, tracks_method, src, scene, K)
        original = src.rgb.astype(np.float32) / 255.0
        for direction in ARCBALL_DIRECTIONS:
            traj = arcball(direction, T, degrees)
            out = render_field(fld, traj, backend=backend)
            cams = src.c2w @ traj.c2w  # the new camera in the world: c2w_src(t) · offset(t)
            truth = render_scene(scene, c2w=cams, K=K, times=np.arange(T, dtype=np.float64)).rgb
            truth = truth.astype(np.float32) / 255.0
            frames = [_frame_scores(out.rgb[t], truth[t], out.alpha[t]) for t in range(T)]
            last = _frame_scores(out.rgb[-1], original[-1], out.alpha[-1])
            lp, reason = _lpips_or_reason(out.rgb[-1], original[-1])
            lpips_reason = lpips_reason or reason
            runs.append(
                {
                    "name": f"synth-{seed}",
                    "seed": int(seed),
                    "direction": direction,
                    "last_frame": {
                        "psnr": last["psnr"],
                        "ssim": last["ssim"],
                        "lpips": lp if lp is not None else "unavailable",
                    },
                    "mean_over_frames": {k: _finite_mean([f[k] for f in frames]) for k in frames[0]},
                    "per_frame": frames,
                }
            )
            per_frame_all.append(frames)
            if task is not None:
                progress.advance(task)
    lp_values = [r["last_frame"]["lpips"] for r in runs if r["last_frame"]["lpips"] != "unavailable"]
    summary = {
        "last_frame": {
            "psnr": _finite_mean([r["last_frame"]["psnr"] for r in runs]),
            "ssim": _finite_mean([r["last_frame"]["ssim"] for r in runs]),
            "lpips": _finite_mean(lp_values) if lp_values else "unavailable",
        },
        "mean_over_frames": {
            k: _finite_mean([r["mean_over_frames"][k] for r in runs]) for k in runs[0]["mean_over_frames"]
        },
        "per_direction": {
            d: {
                "last_psnr": _finite_mean([r["last_frame"]["psnr"] for r in runs if r["direction"] == d]),
                "last_ssim": _finite_mean([r["last_frame"]["ssim"] for r in runs if r["direction"] == d]),
                "mean_psnr": _finite_mean(
                    [r["mean_over_frames"]["psnr"] for r in runs if r["direction"] == d]
                ),
                "mean_psnr_covered": _finite_mean(
                    [r["mean_over_frames"]["psnr_covered"] for r in runs if r["direction"] == d]
                ),
                "mean_coverage": _finite_mean(
                    [r["mean_over_frames"]["coverage"] for r in runs if r["direction"] == d]
                ),
            }
            for d in ARCBALL_DIRECTIONS
        },
    }
    return {
        "format": "gsdit-eval-novel-view",
        "version": 1,
        "data": "synth",
        "protocol": {
            "seeds": list(seeds),
            "frames": T,
            "size": S,
            "trajectory": f"arcball:DIR:{degrees:g}",
            "directions": list(ARCBALL_DIRECTIONS),
            "field": field_kind,
            "tracks": tracks_method if field_kind == "tracks" else None,
            "coverage_threshold": COVERAGE_THRESHOLD,
            "last_frame_reference": "original last frame",
            "per_frame_reference": "ray-cast true novel view c2w_src(t) @ offset(t) at time t",
        },
        "lpips": "available" if lp_values else _unavailable(lpips_reason),
        "summary": summary,
        "curves": _curves(per_frame_all),
        "runs": runs,
        "seconds": time.perf_counter() - t0,
    }


def _novel_view_rgbd(path, stride, max_frames, backend, progress) -> dict[str, Any]:
    from gsdit.camera import Trajectory
    from gsdit.field import from_reference_frame, render_field
    from gsdit.io.rgbd import load_rgbd_folder

    t0 = time.perf_counter()
    p = default_rgbd_path() if path is None else Path(path)
    if not p.is_dir():
        raise InputError(f"RGB-D folder not found: {p} (pass the 7-Scenes folder as PATH)")
    if stride < 1:
        raise InputError(f"--stride must be >= 1, got {stride}")
    clip = load_rgbd_folder(p, max_frames=max_frames)
    if clip.c2w is None or clip.depth is None:
        raise InputError(f"{p}: needs depth and poses")
    idx = np.arange(0, clip.num_frames, stride)
    frames, depth, c2w = clip.frames[idx], clip.depth[idx], clip.c2w[idx]
    fld = from_reference_frame(frames, depth, clip.K, c2w, reference=0)
    traj = Trajectory(c2w=c2w, mode="global", name="recorded cameras")
    task = progress.add_task("novel view (rgbd)", total=len(idx)) if progress is not None else None
    out = render_field(
        fld,
        traj,
        src_c2w=c2w,
        backend=backend,
        on_frame=(lambda i: progress.advance(task)) if task is not None else None,
    )
    real = frames.astype(np.float32) / 255.0
    per_frame = [_frame_scores(out.rgb[k], real[k], out.alpha[k]) for k in range(len(idx))]
    lp, reason = _lpips_or_reason(out.rgb[-1], real[-1])
    for k, f in enumerate(per_frame):
        f["frame"] = int(idx[k])
    return {
        "format": "gsdit-eval-novel-view",
        "version": 1,
        "data": "rgbd",
        "protocol": {
            "path": str(p),
            "reference_frame": 0,
            "frames": [int(i) for i in idx],
            "stride": stride,
            "field": "from_reference_frame (frame 0 lifted with sensor depth)",
            "trajectory": "global: the recorded camera poses",
            "coverage_threshold": COVERAGE_THRESHOLD,
        },
        "lpips": "available" if lp is not None else _unavailable(reason),
        "summary": {
            "last_frame": {
                "psnr": per_frame[-1]["psnr"],
                "ssim": per_frame[-1]["ssim"],
                "lpips": lp if lp is not None else "unavailable",
            },
            "mean_over_frames": {
                k: _finite_mean([f[k] for f in per_frame[1:]]) for k in per_frame[0] if k != "frame"
            },
        },
        "curves": {k: [f[k] for f in per_frame] for k in per_frame[0]},
        "seconds": time.perf_counter() - t0,
    }


# ---------------------------------------------------------------------------------------------------------
# Reports: JSON, tables, plots
# ---------------------------------------------------------------------------------------------------------


def write_report(report: dict[str, Any], json_path: str | Path, plot_path: str | Path | None = None) -> Path:
    """Write the report as JSON (non-finite numbers as null) and its plot (default: the JSON's .png)."""
    from gsdit.io.atomic import atomic_path

    json_path = Path(json_path)
    png = Path(plot_path) if plot_path is not None else json_path.with_suffix(".png")
    report = dict(report, plot=png.name if png.parent == json_path.parent else str(png))
    with atomic_path(json_path) as tmp:
        tmp.write_text(json.dumps(jsonable(report), indent=1) + "\n")
    if report["format"] == "gsdit-eval-tracking":
        plot_tracking([report], png)
    else:
        plot_novel_view(report, png)
    return png


def _fmt(v: Any, pct: bool = True) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "–"
    if isinstance(v, str):
        return v
    return f"{100 * v:.1f}" if pct else f"{v:.2f}"


def tracking_table(report: dict[str, Any]):
    """A rich Table: one row per video and the mean, 2D AJ/<δ/OA and 3D AJ/APD/OA (×100)."""
    from rich.table import Table

    table = Table(
        title=f"tracking · {report['method']} on {report['data']} (×100; 2D on 256², 3D "
        f"{report['protocol'].get('scaling_3d', 'median')} scaling)"
    )
    table.add_column("video", min_width=min(24, max(len(v["name"]) for v in report["videos"])))
    table.add_column("queries", justify="right")
    cols = []
    for g, label in (("tapvid", "2D"), ("tapvid3d", "3D")):
        if g in report["metrics"]:
            for k, name in (
                ("average_jaccard", "AJ"),
                ("average_pts_within_thresh", "<δ avg" if g == "tapvid" else "APD"),
                ("occlusion_accuracy", "OA"),
            ):
                table.add_column(f"{label} {name}", justify="right")
                cols.append((g, k))
    un = report["metrics"].get("tapvid3d_unscaled")
    if un is not None:
        aj, apd = _fmt(un["average_jaccard"]), _fmt(un["average_pts_within_thresh"])
        table.caption = f"3D without rescaling: AJ {aj}, APD {apd}"
    for v in report["videos"]:
        table.add_row(v["name"], str(v["num_queries"]), *[_fmt(v.get(g, {}).get(k)) for g, k in cols])
    table.add_section()
    n = sum(v["num_queries"] for v in report["videos"])
    table.add_row("[bold]mean", str(n), *[f"[bold]{_fmt(report['metrics'][g][k])}" for g, k in cols])
    return table


def novel_view_table(report: dict[str, Any]):
    """A rich Table of the novel-view report: per direction (synth) or the summary (rgbd)."""
    from rich.table import Table

    s = report["summary"]
    if report["data"] == "synth":
        table = Table(
            title=f"novel view · arcball 30° on synth ({report['protocol']['field']} field); "
            f"LPIPS {'available' if report['lpips'] == 'available' else 'unavailable'}"
        )
        for c in ("direction", "last PSNR", "last SSIM", "mean PSNR", "PSNR covered", "coverage"):
            table.add_column(c, justify="right" if c != "direction" else "left")
        for d, r in s["per_direction"].items():
            table.add_row(
                d,
                _fmt(r["last_psnr"], False),
                _fmt(r["last_ssim"], False),
                _fmt(r["mean_psnr"], False),
                _fmt(r["mean_psnr_covered"], False),
                _fmt(r["mean_coverage"], False),
            )
        table.add_section()
        m = s["mean_over_frames"]
        table.add_row(
            "[bold]all",
            _fmt(s["last_frame"]["psnr"], False),
            _fmt(s["last_frame"]["ssim"], False),
            _fmt(m["psnr"], False),
            _fmt(m["psnr_covered"], False),
            _fmt(m["coverage"], False),
        )
        return table
    table = Table(title="novel view · frame 0 rendered into the recorded cameras (rgbd)")
    for c in ("", "PSNR", "PSNR covered", "PSNR uncovered", "SSIM", "SSIM covered", "coverage", "LPIPS"):
        table.add_column(c, justify="right" if c else "left")
    m, last = s["mean_over_frames"], s["last_frame"]
    curves = report["curves"]
    table.add_row(
        "mean over frames > 0",
        _fmt(m["psnr"], False),
        _fmt(m["psnr_covered"], False),
        _fmt(m["psnr_uncovered"], False),
        _fmt(m["ssim"], False),
        _fmt(m["ssim_covered"], False),
        _fmt(m["coverage"], False),
        "",
    )
    table.add_row(
        "last frame",
        _fmt(last["psnr"], False),
        _fmt(curves["psnr_covered"][-1], False),
        _fmt(curves["psnr_uncovered"][-1], False),
        _fmt(last["ssim"], False),
        _fmt(curves["ssim_covered"][-1], False),
        _fmt(curves["coverage"][-1], False),
        _fmt(last["lpips"], False),
    )
    return table


def plot_tracking(reports: list[dict[str, Any]], path: str | Path) -> None:
    """Metric against threshold (δ px) for one or more tracking reports: 2D and 3D, <δ and Jaccard."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from gsdit.io.atomic import save_figure

    groups = [g for g in ("tapvid", "tapvid3d") if any(g in r["metrics"] for r in reports)]
    fig, axes = plt.subplots(1, len(groups), figsize=(5.2 * len(groups), 4.0), squeeze=False)
    for ax, g in zip(axes[0], groups, strict=True):
        for n, r in enumerate(reports):
            if g not in r["metrics"]:
                continue
            m = r["metrics"][g]
            for key, style in (("pts_within", "-o"), ("jaccard", "--s")):
                y = [m.get(f"{key}_{d}") for d in THRESHOLDS]
                y = [np.nan if v is None else 100 * v for v in y]
                label = f"{r['method']} · {'<δ' if key == 'pts_within' else 'Jaccard'}"
                ax.plot(THRESHOLDS, y, style, color=f"C{n}", label=label)
        ax.set_xscale("log", base=2)
        ax.set_xticks(THRESHOLDS, [str(d) for d in THRESHOLDS])
        ax.set_ylim(0, 100)
        ax.set_xlabel("threshold δ (px at 256)")
        ax.set_ylabel("%")
        ax.grid(alpha=0.3)
        title = "2D TAP-Vid" if g == "tapvid" else "3D TAPVid-3D"
        ax.set_title(f"{title} · {reports[0]['data']}")
        ax.legend(fontsize=8)
    fig.tight_layout()
    save_figure(fig, path, dpi=110)


def plot_novel_view(report: dict[str, Any], path: str | Path) -> None:
    """PSNR (all / covered / uncovered) and coverage against frame."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from gsdit.io.atomic import save_figure

    c = report["curves"]
    x = c["frame"] if "frame" in c else list(range(len(c["psnr"])))
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10.4, 4.0))
    for key, label in (("psnr", "whole frame"), ("psnr_covered", "covered"), ("psnr_uncovered", "uncovered")):
        a1.plot(x, [np.nan if v is None else v for v in c[key]], "-o", ms=3, label=label)
    a1.set_xlabel("frame")
    a1.set_ylabel("PSNR (dB)")
    a1.grid(alpha=0.3)
    a1.legend(fontsize=8)
    a2.plot(x, c["coverage"], "-o", ms=3, label="coverage (alpha ≥ 0.5)")
    a2.plot(x, c["ssim"], "-s", ms=3, label="SSIM")
    a2.set_ylim(0, 1.02)
    a2.set_xlabel("frame")
    a2.grid(alpha=0.3)
    a2.legend(fontsize=8)
    if report["data"] == "synth":
        title = f"arcball 30° · 8 directions · {len(report['protocol']['seeds'])} scenes (mean)"
    else:
        title = "frame 0 rendered into the recorded cameras"
    fig.suptitle(f"novel view · {report['data']} · {title}")
    fig.tight_layout()
    save_figure(fig, path, dpi=110)
