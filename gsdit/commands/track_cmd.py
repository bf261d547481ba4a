"""``gsdit track``: dense tracks of every query-frame pixel of a video, saved as ``tracks.npz``.

The clip and its depth are loaded exactly as ``gsdit render`` loads them (same options, same helpers), so
the ``tracks.npz`` written here feeds ``gsdit render --field-from tracks --tracks tracks.npz`` directly.
Beside it goes a visualisation video (:mod:`gsdit.tracking.visualize`). Both files are written only once
tracking has succeeded, each atomically; bad input stops before anything is written.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np
import typer

from gsdit.errors import InputError
from gsdit.tracking.predictor import INIT_SOURCES
from gsdit.utils.progress import console, make_progress

__all__ = ["TRACK_OPTIONS", "track_command", "default_vis_path"]


def default_vis_path(out: Path) -> Path:
    """``tracks.npz`` → ``tracks_vis.mp4`` in the same folder."""
    return out.with_name(f"{out.stem}_vis.mp4")


def _check_output(path: Path, flag: str, suffix: str) -> None:
    """Fail now, before any work, if ``path`` could not be written later (nothing is created here)."""
    if path.suffix.lower() != suffix:
        raise InputError(f"{flag} {path} must end in {suffix}")
    if path.is_dir():
        raise InputError(f"{flag} {path} is a folder")
    p = path.parent
    while not p.exists() and p != p.parent:
        p = p.parent
    if not p.is_dir():
        raise InputError(f"{flag} {path}: cannot create its folder ({p} is not a folder)")
    if not os.access(p, os.W_OK | os.X_OK):
        raise InputError(f"{flag} {path}: folder {p} is not writable")


def _check_device(device: str | None) -> None:
    if device is None:
        return
    import torch

    try:
        dev = torch.device(device)
    except (RuntimeError, ValueError):
        raise InputError(f"--device {device!r} is not a device (cpu, cuda, cuda:1, ...)") from None
    if dev.type == "cuda" and not torch.cuda.is_available():
        raise InputError(f"--device {device}: CUDA is not available here")


def _d3dpt_predictor(weights: Path | None, device: str | None, **init):
    """The D3D-PT predictor, loaded before any heavy work so a missing weight file fails first."""
    from gsdit.tracking.predictor import D3DPTPredictor
    from gsdit.tracking.weights import weight_paths

    if weights is not None and not weight_paths(weights)[0].is_file():
        raise InputError(f"--weights not found: {weight_paths(weights)[0]}")
    return D3DPTPredictor.from_pretrained(weights, device=device, **init)


# `gsdit track`'s own options. The clip and depth options (VIDEO, --depth..., --frames, --size, ...) are
# `gsdit render`'s: cli.py adds them (`_as_command(..., only=CLIP_OPTIONS)`), so both load a clip alike.
TRACK_OPTIONS = (
    ("out", Path, typer.Option(..., "--out", "-o", help="tracks.npz to write.")),
    (
        "method",
        str,
        typer.Option("d3dpt", "--method", "-m", help="d3dpt (learned), dis or init (baselines)."),
    ),
    (
        "weights",
        Path | None,
        typer.Option(
            None, help="D3D-PT weights: NAME, NAME.safetensors or a folder (default: the shipped weights)."
        ),
    ),
    (
        "init",
        str,
        typer.Option(
            "lk", help="Sparse initial tracks of D3D-PT: lk (weight-free) or cotracker3 (--init-weights)."
        ),
    ),
    (
        "init_weights",
        Path | None,
        typer.Option(
            None, help="CoTracker3 checkpoint for --init cotracker3 (scaled_offline.pth, or .safetensors)."
        ),
    ),
    (
        "init_stride",
        int | None,
        typer.Option(
            None, help="Grid spacing (px) of the sparse initial tracks (default: lk 4, cotracker3 8)."
        ),
    ),
    (
        "query_frame",
        int,
        typer.Option(0, "--query-frame", "-q", help="Frame whose every pixel is tracked."),
    ),
    (
        "vis",
        Path | None,
        typer.Option(None, help="Track visualisation mp4 (default: beside --out as <stem>_vis.mp4)."),
    ),
    ("no_vis", bool, typer.Option(False, "--no-vis", help="Do not write the visualisation video.")),
    ("vis_stride", int, typer.Option(16, help="Grid spacing (px) of the query points drawn in the video.")),
    (
        "device",
        str | None,
        typer.Option(
            None, help="cpu, cuda, cuda:1 for D3D-PT (default: cuda if available) and a depth model (cpu)."
        ),
    ),
)


def track_command(
    video: Path,
    out: Path,
    depth: str | None = None,
    depth_scale: float | None = None,
    depth_pattern: str | None = None,
    median_depth: float = 2.0,
    method: str = "d3dpt",
    weights: Path | None = None,
    init: str = "lk",
    init_weights: Path | None = None,
    init_stride: int | None = None,
    query_frame: int = 0,
    frames: int | None = None,
    stride: int = 1,
    start: int = 0,
    size: str | None = None,
    resize_mode: str = "crop",
    pattern: str | None = None,
    fps: float | None = None,
    fov: float | None = None,
    intrinsics: Path | None = None,
    vis: Path | None = None,
    no_vis: bool = False,
    vis_stride: int = 16,
    device: str | None = None,
) -> None:
    """Track every pixel of the query frame of VIDEO through the clip and save tracks.npz (+ a video).

    d3dpt needs depth: --depth, or the sensor depth of an RGB-D folder; dis and init use 1 m without it.
    """
    from gsdit.cli import _load_source_clip
    from gsdit.io.atomic import atomic_path
    from gsdit.tracking import available_methods, make_tracker, save_tracks
    from gsdit.tracking.visualize import write_track_video

    t0 = time.perf_counter()
    # 1. Arguments that need no file: method, its options, output paths.
    if method not in available_methods():
        raise InputError(f"--method {method!r} is unknown; choose one of {', '.join(available_methods())}")
    if weights is not None and method != "d3dpt":
        raise InputError(f"--weights is for --method d3dpt, not {method!r}")
    if method != "d3dpt" and (init != "lk" or init_weights is not None or init_stride is not None):
        raise InputError(f"--init, --init-weights and --init-stride are for --method d3dpt, not {method!r}")
    if init not in INIT_SOURCES:
        raise InputError(f"--init {init!r} is unknown; choose one of {', '.join(INIT_SOURCES)}")
    if init == "cotracker3" and init_weights is None:
        raise InputError("--init cotracker3 needs --init-weights PATH (a CoTracker3 checkpoint)")
    if init != "cotracker3" and init_weights is not None:
        raise InputError("--init-weights goes with --init cotracker3")
    if init_stride is not None and init_stride < 1:
        raise InputError(f"--init-stride must be >= 1, got {init_stride}")
    if vis is not None and no_vis:
        raise InputError("give either --vis PATH or --no-vis, not both")
    if vis_stride < 1:
        raise InputError(f"--vis-stride must be >= 1, got {vis_stride}")
    _check_device(device)
    vis_path = None if no_vis else (vis if vis is not None else default_vis_path(out))
    _check_output(out, "--out", ".npz")
    if vis_path is not None:
        _check_output(vis_path, "--vis", ".mp4")
        if vis_path.resolve() == out.resolve():
            raise InputError(f"--vis and --out are the same file: {out}")
    init_opts = {"init": init, "init_weights": init_weights, "init_stride": init_stride}
    predictor = _d3dpt_predictor(weights, device, **init_opts) if method == "d3dpt" else None

    # 2. The clip and its depth, as `gsdit render` loads them.
    clip = _load_source_clip(video, frames, stride, start, size, resize_mode, fps, fov, intrinsics, pattern)
    T, H, W = clip.num_frames, clip.height, clip.width
    if not 0 <= query_frame < T:
        raise InputError(f"--query-frame {query_frame} outside 0..{T - 1} (the clip has {T} frames)")
    if depth is not None:
        from gsdit.depth import load_depth

        extra = {} if device is None else {"device": device}
        clip = clip.with_(
            depth=load_depth(
                depth, clip, scale=depth_scale, pattern=depth_pattern, median_depth=median_depth, **extra
            )
        )
    if clip.depth is not None and np.shape(clip.depth) != (T, H, W):
        raise InputError(f"--depth {depth} is {np.shape(clip.depth)}, the clip is {(T, H, W)}")
    if method == "d3dpt" and clip.depth is None:
        raise InputError("method d3dpt needs depth: pass --depth (a file, a PNG folder or a depth model)")

    # 3. Track, draw, and write both files only once everything has succeeded.
    with make_progress() as progress:
        if predictor is not None:
            tracks = predictor.track(clip.frames, clip.depth, clip.K, query_frame, progress=progress)
        else:
            task = progress.add_task(f"track {method}", total=1)
            tracks = make_tracker(method, clip.frames, clip.depth, clip.K).track(query_frame)
            progress.advance(task)
        with atomic_path(out) as tmp_out:
            save_tracks(tracks, tmp_out)
            if vis_path is not None:
                task = progress.add_task("draw tracks", total=1)
                write_track_video(vis_path, clip.frames, tracks, clip.fps, stride=vis_stride)
                progress.advance(task)

    # 4. Summary.
    seconds = time.perf_counter() - t0
    others = [t for t in range(T) if t != query_frame]
    seen = float(tracks.visible[others].mean()) if others else 1.0
    last = float(tracks.visible[T - 1].mean())
    console.print(
        f"track: {method} on {T}x{H}x{W} (TxHxW) from query frame {query_frame}: "
        f"visible {100 * seen:.1f}% of point-frames, {100 * last:.1f}% in the last frame; "
        f"{seconds:.1f} s in all",
        highlight=False,
    )
    console.print(f"  tracks: {out}", highlight=False)
    if vis_path is not None:
        console.print(f"  video:  {vis_path}", highlight=False)
