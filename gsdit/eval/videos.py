"""The benchmark videos: sparse ground-truth queries of each data source as :class:`EvalVideo`.

- ``synth``: the held-out synthetic set (:data:`~gsdit.core.seeds.BENCHMARK_SYNTH_SEEDS`, scenes of
  :func:`gsdit.synth.dataset.sequence_scene`, 24 frames at 256²) with exact dense ground truth
  (:func:`gsdit.synth.groundtruth.dense_tracks`) from query frame 0.
- ``rgbd``: the posed RGB-D recording, cut into consecutive clips of
  :data:`~gsdit.core.seeds.RGBD_CLIP_FRAMES` frames, ground truth from depth and poses
  (:func:`gsdit.eval.rgbd_gt.rgbd_tracks`) from each clip's first frame.
- ``tapvid PATH``: a TAP-Vid pickle, read as the official evaluation reads it (256×256, "first" queries);
  2D ground truth only. The baselines get no depth (a constant 1 m).
- ``tapvid3d PATH``: a TAPVid-3D npz file or a folder of them; 3D ground truth only. TAPVid-3D ships no
  depth maps, so the baselines get a constant 1 m.

For dense ground truth the queries are a fixed random subset of :data:`EVAL_NUM_QUERIES` query-frame
pixels per video (those with a surface / with sensor depth), drawn with
``default_rng((EVAL_QUERY_SEED, video seed))``; every query is at the query frame (TAP-Vid's ``"first"``
mode).
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from gsdit.camera import default_K
from gsdit.core.seeds import (
    BENCHMARK_SYNTH_FRAMES,
    BENCHMARK_SYNTH_SEEDS,
    BENCHMARK_SYNTH_SIZE,
    EVAL_NUM_QUERIES,
    EVAL_QUERY_SEED,
    EVAL_SEEDS,
    RGBD_CLIP_FRAMES,
)
from gsdit.errors import InputError
from gsdit.eval.datasets import iter_tapvid_pickle, load_tapvid3d_npz, tapvid3d_eval_scale
from gsdit.eval.rgbd_gt import rgbd_tracks
from gsdit.io.rgbd import load_rgbd_folder
from gsdit.synth.dataset import sequence_scene
from gsdit.synth.groundtruth import dense_tracks, tapvid_arrays
from gsdit.synth.raycast import render_scene

__all__ = [
    "EvalVideo",
    "MIN_SYNTH_FRAMES",
    "MIN_SYNTH_SIZE",
    "MAX_SYNTH_PIXELS",
    "default_rgbd_path",
    "check_synth_shape",
    "check_rgbd_folder",
    "synth_seeds",
    "sample_dense_queries",
    "synth_videos",
    "rgbd_videos",
    "tapvid_videos",
    "tapvid3d_files",
    "tapvid3d_videos",
]

MIN_SYNTH_FRAMES = 2
MIN_SYNTH_SIZE = 16
MAX_SYNTH_PIXELS = 2**26
"""frames × size² of one synthetic video at most (about 64 M pixels: its frames, depth and dense ground
truth are held in memory; the benchmark's 24 × 256² is 1.6 M)."""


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


def check_synth_shape(frames: int, size: int) -> None:
    """Refuse synthetic videos shorter than 2 frames, smaller than 16 px or over :data:`MAX_SYNTH_PIXELS`."""
    if int(frames) < MIN_SYNTH_FRAMES:
        raise InputError(f"--frames must be >= {MIN_SYNTH_FRAMES} for synthetic videos, got {frames}")
    if int(size) < MIN_SYNTH_SIZE:
        raise InputError(f"--size must be >= {MIN_SYNTH_SIZE} px for synthetic videos, got {size}")
    if int(frames) * int(size) ** 2 > MAX_SYNTH_PIXELS:
        raise InputError(
            f"--frames {frames} × --size {size}² is over {MAX_SYNTH_PIXELS} pixels for one synthetic video "
            "(held in memory); use fewer frames or a smaller size"
        )


def synth_seeds(num_videos: int | None) -> tuple[int, ...]:
    """The benchmark seeds, or the first ``num_videos`` held-out seeds."""
    if num_videos is None:
        return BENCHMARK_SYNTH_SEEDS
    if not 1 <= int(num_videos) <= len(EVAL_SEEDS):
        raise InputError(f"--videos must be in 1..{len(EVAL_SEEDS)} for synth, got {num_videos}")
    return tuple(EVAL_SEEDS[: int(num_videos)])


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


def _eval_intrinsics(K: np.ndarray, H: int, W: int) -> np.ndarray:  # [4] at TAPVid-3D's resolution
    _, factor = tapvid3d_eval_scale(H, W)
    return np.array([K[0, 0], K[1, 1], K[0, 2], K[1, 2]], dtype=np.float64) * factor


def _dense_video(name, frames, depth, K, tracks, valid_q, num_queries, seed, meta) -> EvalVideo:
    """Sparse queries from dense ground truth (all at the tracks' query frame)."""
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


def check_rgbd_folder(path: str | Path | None) -> Path:
    """The RGB-D folder to read (default :func:`default_rgbd_path`); refused when it is not a folder."""
    p = default_rgbd_path() if path is None else Path(path)
    if not p.is_dir():
        raise InputError(f"RGB-D folder not found: {p} (pass the 7-Scenes folder as PATH)")
    return p


def rgbd_videos(
    path: str | Path | None = None,
    clip_frames: int = RGBD_CLIP_FRAMES,
    num_clips: int | None = None,
    num_queries: int = EVAL_NUM_QUERIES,
) -> Iterator[EvalVideo]:
    """Consecutive clips of a posed RGB-D folder, ground truth from depth and poses (module docstring).

    The recording is read and checked when this is called; each clip's ground truth as it is yielded.
    """
    if clip_frames < 2:
        raise InputError(f"clip length must be >= 2 frames, got {clip_frames}")
    if num_clips is not None and num_clips < 1:
        raise InputError(f"--videos must be >= 1, got {num_clips}")
    p = check_rgbd_folder(path)
    clip = load_rgbd_folder(p)
    if clip.c2w is None or clip.depth is None:
        raise InputError(f"{p}: RGB-D evaluation needs depth and *.pose.txt poses")
    starts = list(range(0, clip.num_frames - clip_frames + 1, clip_frames))
    if not starts:
        raise InputError(f"{p} has {clip.num_frames} frames, fewer than one clip of {clip_frames}")
    if num_clips is not None:
        starts = starts[:num_clips]
    return _rgbd_clips(clip, starts, clip_frames, num_queries)


def _rgbd_clips(clip, starts: list[int], clip_frames: int, num_queries: int) -> Iterator[EvalVideo]:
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


def tapvid_videos(path: str | Path) -> Iterator[EvalVideo]:
    """A TAP-Vid pickle at 256×256 with "first" queries, as the official evaluation reads it (the file is
    read and checked when this is called)."""
    return (_tapvid_video(s) for s in iter_tapvid_pickle(path, query_mode="first"))


def _tapvid_video(s: dict[str, Any]) -> EvalVideo:
    frames = s["frames"]
    H, W = frames.shape[1:3]
    return EvalVideo(
        name=s["name"],
        frames=frames,
        depth=None,
        K=default_K(W, H),
        query_t=s["query_t"],
        query_xy=s["query_xy"],
        gt_xy=s["target_xy"],
        gt_visible=~s["occluded"][0],
        query_mode="first",
        raster={"query_points": s["query_points"][0], "target_points": s["target_points"][0]},
    )


def tapvid3d_files(path: str | Path) -> list[Path]:
    """The npz files of a TAPVid-3D PATH (one file or a folder of them); refused when there are none."""
    p = Path(path)
    files = sorted(p.glob("*.npz")) if p.is_dir() else [p]
    if not files or not files[0].is_file():
        raise InputError(f"no TAPVid-3D npz file at {p}")
    return files


def tapvid3d_videos(path: str | Path) -> Iterator[EvalVideo]:
    """TAPVid-3D npz files (one file or a folder of them); 3D ground truth only.

    Every file is read and checked when this is called (without decoding its frames); each video's frames
    are decoded as it is yielded.
    """
    files = tapvid3d_files(path)
    for f in files:
        load_tapvid3d_npz(f, decode_frames=False)
    return _tapvid3d_samples(files)


def _tapvid3d_samples(files: list[Path]) -> Iterator[EvalVideo]:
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
