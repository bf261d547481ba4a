"""The novel-view benchmark: the pseudo 4D Gaussian field rendered against ground-truth views.

- ``synth``: the paper's arcball protocol — for each held-out scene the pseudo 4D Gaussian field
  (per-frame depth lifting by default, or dense tracks) is rendered along ``arcball:DIR:30`` for the 8
  directions; the last frame (camera back at the identity) is compared with the original last frame
  (PSNR / SSIM / LPIPS). Our scenes also have true novel views — ``render_scene`` with camera
  c2w_src(t) · offset(t) at time t — so every frame is scored as well, over the whole image and inside /
  outside the render's coverage mask (alpha ≥ 0.5).
- ``rgbd``: frame 0 lifted with its sensor depth (:func:`gsdit.field.from_reference_frame`) and rendered
  into the real cameras of the recording (a global trajectory of the clip's poses); each real frame is
  the ground truth.
- ``references`` (``--references auto|N|i,j,k``): a multi-reference field (:mod:`gsdit.field.multi`)
  instead — synth: references carried by dense tracks (``--tracks``, ground truth by default); rgbd:
  references carried by the recorded poses, the sensor depth completed (:func:`gsdit.depth.complete_depth`).

LPIPS is reported only when the ``lpips`` package and its weights are present; otherwise the report says
``"unavailable"`` with the reason, never a stand-in number.
"""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Any

import numpy as np

from gsdit.camera import ARCBALL_DIRECTIONS, Trajectory, arcball
from gsdit.core.seeds import BENCHMARK_SYNTH_FRAMES, BENCHMARK_SYNTH_SIZE
from gsdit.depth.complete import complete_depth
from gsdit.errors import InputError
from gsdit.eval.image import SSIM_RADIUS, LPIPSUnavailable, lpips_distance, psnr, ssim_map
from gsdit.eval.report import NovelViewReport
from gsdit.eval.videos import check_rgbd_folder, check_synth_shape, synth_seeds
from gsdit.field import from_depth, from_reference_frame, from_tracks, render_field
from gsdit.field.multi import (
    ReferenceField,
    choose_references,
    fuse_references,
    parse_references,
)
from gsdit.io.rgbd import load_rgbd_folder
from gsdit.render.rasterize import BACKENDS, gsplat_available
from gsdit.synth.dataset import sequence_scene
from gsdit.synth.groundtruth import dense_tracks
from gsdit.synth.raycast import render_scene
from gsdit.tracking.api import available_methods, track

__all__ = ["NOVEL_VIEW_DATA", "FIELDS", "COVERAGE_THRESHOLD", "eval_novel_view"]

NOVEL_VIEW_DATA = ("synth", "rgbd")
FIELDS = ("depth", "tracks")
COVERAGE_THRESHOLD = 0.5


def _lpips_or_reason(a: np.ndarray, b: np.ndarray) -> tuple[float | None, str | None]:
    try:
        return lpips_distance(a, b), None
    except LPIPSUnavailable as e:
        return None, str(e)


def _unavailable(reason: str | None) -> str:
    """The report's LPIPS status line: "unavailable: <why>"."""
    return "unavailable: " + (reason or "not computed").removeprefix("LPIPS unavailable: ")


def _ssim_parts(a: np.ndarray, b: np.ndarray, mask: np.ndarray) -> tuple[float, float, float]:
    """SSIM (scikit-image semantics, see :mod:`gsdit.eval.image`) over all, inside and outside ``mask``."""
    s = ssim_map(a, b)
    r = SSIM_RADIUS
    interior = s[r:-r, r:-r].mean(axis=-1)
    m = mask[r:-r, r:-r]
    full = float(np.mean(np.mean(s[r:-r, r:-r], axis=(0, 1))))
    inside = float(interior[m].mean()) if m.any() else float("nan")
    outside = float(interior[~m].mean()) if (~m).any() else float("nan")
    return full, inside, outside


def _frame_scores(render: np.ndarray, gt: np.ndarray, alpha: np.ndarray) -> dict[str, float]:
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


def _multi(references, build, T):
    spec = parse_references(references, T)
    if spec == "auto":
        fld, refs, _ = choose_references(build, T)
        return fld, refs
    return fuse_references([build(r) for r in spec]), list(spec)


def _synth_field(kind: str, tracks_method: str, render, scene, K, references=None):
    if references is not None:

        def build(r: int) -> ReferenceField:
            if tracks_method == "gt":
                tr = dense_tracks(scene, r)
            else:
                tr = track(render.rgb, render.depth, K, r, method=tracks_method)
            f = from_tracks(tr, render.rgb, K=K)
            return ReferenceField(f)

        return _multi(references, build, render.rgb.shape[0])
    if kind == "depth":
        return from_depth(render.rgb, render.depth, K), []
    if tracks_method == "gt":
        tracks = dense_tracks(scene, 0)
    else:
        tracks = track(render.rgb, render.depth, K, 0, method=tracks_method)
    return from_tracks(tracks, render.rgb, K=K), [0]


def _check_options(
    data, path, num_videos, field, tracks_method, degrees, stride, rgbd_frames, backend, T, S, references
):
    """Every argument of :func:`eval_novel_view`, before any scene is rendered or recording read."""
    if references is not None:
        parse_references(references, 1 << 30)
    if data not in NOVEL_VIEW_DATA:
        raise InputError(f"--data must be one of {', '.join(NOVEL_VIEW_DATA)}, got {data!r}")
    if field not in FIELDS:
        raise InputError(f"--field must be 'depth' or 'tracks', got {field!r}")
    methods = ("gt", *(m for m in available_methods() if m != "d3dpt"))
    if tracks_method not in methods:
        raise InputError(f"--tracks must be one of {', '.join(methods)}, got {tracks_method!r}")
    if not math.isfinite(float(degrees)):
        raise InputError(f"--degrees must be a finite angle, got {degrees}")
    if backend not in BACKENDS:
        raise InputError(f"--backend must be one of {', '.join(BACKENDS)}, got {backend!r}")
    if backend == "gsplat" and not gsplat_available():
        raise InputError("--backend gsplat needs CUDA and the gsplat package (pip install gsplat)")
    if data == "synth":
        if path is not None:
            raise InputError(f"--data synth takes no PATH, got {path}")
        check_synth_shape(T, S)
        synth_seeds(num_videos)
        if references is not None:
            parse_references(references, T)  # frames outside the scenes' 0..T-1, before any scene
        return
    if int(stride) < 1:
        raise InputError(f"--stride must be >= 1, got {stride}")
    if rgbd_frames is not None and int(rgbd_frames) < 1:
        raise InputError(f"--frames must be >= 1, got {rgbd_frames}")
    check_rgbd_folder(path)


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
    references: str | None = None,
) -> NovelViewReport:
    """Novel-view synthesis of the pseudo 4D Gaussian field against ground-truth views (module docstring).

    ``frames`` and ``size`` set the synthetic scenes (the benchmark uses the defaults). Every argument is
    checked before any work.
    """
    _check_options(
        data,
        path,
        num_videos,
        field,
        tracks_method,
        degrees,
        rgbd_stride,
        rgbd_frames,
        backend,
        frames,
        size,
        references,
    )
    if data == "synth":
        return _novel_view_synth(
            num_videos, field, tracks_method, degrees, backend, progress, frames, size, references
        )
    return _novel_view_rgbd(path, rgbd_stride, rgbd_frames, backend, progress, references)


def _direction_summary(runs: list[dict[str, Any]], d: str) -> dict[str, float]:
    mine = [r for r in runs if r["direction"] == d]
    return {
        "last_psnr": _finite_mean([r["last_frame"]["psnr"] for r in mine]),
        "last_ssim": _finite_mean([r["last_frame"]["ssim"] for r in mine]),
        "mean_psnr": _finite_mean([r["mean_over_frames"]["psnr"] for r in mine]),
        "mean_psnr_covered": _finite_mean([r["mean_over_frames"]["psnr_covered"] for r in mine]),
        "mean_coverage": _finite_mean([r["mean_over_frames"]["coverage"] for r in mine]),
    }


def _novel_view_synth(
    num_videos, field_kind, tracks_method, degrees, backend, progress, T: int, S: int, references=None
) -> NovelViewReport:
    t0 = time.perf_counter()
    seeds = synth_seeds(num_videos)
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
        fld, refs = _synth_field(field_kind, tracks_method, src, scene, K, references)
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
                    "references": refs,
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
        "per_direction": {d: _direction_summary(runs, d) for d in ARCBALL_DIRECTIONS},
    }
    return NovelViewReport(
        data="synth",
        protocol={
            "seeds": list(seeds),
            "frames": T,
            "size": S,
            "trajectory": f"arcball:DIR:{degrees:g}",
            "directions": list(ARCBALL_DIRECTIONS),
            "field": field_kind if references is None else f"multi-reference ({references})",
            "tracks": tracks_method if field_kind == "tracks" or references is not None else None,
            "coverage_threshold": COVERAGE_THRESHOLD,
            "last_frame_reference": "original last frame",
            "per_frame_reference": "ray-cast true novel view c2w_src(t) @ offset(t) at time t",
        },
        lpips="available" if lp_values else _unavailable(lpips_reason),
        summary=summary,
        curves=_curves(per_frame_all),
        runs=runs,
        seconds=time.perf_counter() - t0,
    )


def _novel_view_rgbd(path, stride, max_frames, backend, progress, references=None) -> NovelViewReport:
    t0 = time.perf_counter()
    p = check_rgbd_folder(path)
    clip = load_rgbd_folder(p, max_frames=max_frames)
    if clip.c2w is None or clip.depth is None:
        raise InputError(f"{p}: needs depth and poses")
    idx = np.arange(0, clip.num_frames, stride)
    frames, depth, c2w = clip.frames[idx], clip.depth[idx], clip.c2w[idx]
    refs = [0]
    if references is None:
        fld = from_reference_frame(frames, depth, clip.K, c2w, reference=0)
    else:
        depth, _ = complete_depth(depth)

        def build(r: int) -> ReferenceField:
            f = from_reference_frame(frames, depth, clip.K, c2w, reference=r)
            return ReferenceField(f)

        fld, refs = _multi(references, build, len(idx))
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
    return NovelViewReport(
        data="rgbd",
        protocol={
            "path": str(p),
            "reference_frame": int(idx[refs[0]]),
            "references": [int(idx[r]) for r in refs],
            "frames": [int(i) for i in idx],
            "stride": stride,
            "field": "from_reference_frame (frame 0 lifted with sensor depth)"
            if references is None
            else f"multi-reference ({references}) carried by the poses, completed sensor depth",
            "trajectory": "global: the recorded camera poses",
            "coverage_threshold": COVERAGE_THRESHOLD,
        },
        lpips="available" if lp is not None else _unavailable(reason),
        summary={
            "last_frame": {
                "psnr": per_frame[-1]["psnr"],
                "ssim": per_frame[-1]["ssim"],
                "lpips": lp if lp is not None else "unavailable",
            },
            "mean_over_frames": {
                k: _finite_mean([f[k] for f in per_frame[1:]]) for k in per_frame[0] if k != "frame"
            },
        },
        curves={k: [f[k] for f in per_frame] for k in per_frame[0]},
        seconds=time.perf_counter() - t0,
    )
