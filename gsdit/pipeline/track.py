"""``track``: dense tracks of every query-frame pixel of a clip, saved as ``tracks.npz`` (+ a video).

The clip and its depth are loaded exactly as :func:`gsdit.pipeline.render.render` loads them (the same
option groups and helpers), so the ``tracks.npz`` written here feeds ``gsdit render --field-from tracks``
directly. Both files are written only once tracking has succeeded, each atomically, and bad input stops
before anything is written.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from gsdit.core.tracks import Tracks
from gsdit.errors import InputError
from gsdit.io.clip import Clip
from gsdit.io.outputs import check_output_file
from gsdit.io.tracks import save_tracks
from gsdit.pipeline.options import ClipOptions, DepthOptions, opt
from gsdit.pipeline.sizes import check_frames
from gsdit.pipeline.source import default_depth_model, load_source, with_depth
from gsdit.tracking import available_methods, make_tracker
from gsdit.tracking.visualize import write_track_video
from gsdit.utils.devices import check_device

__all__ = ["TrackOptions", "TrackResult", "check_track_options", "track_clip", "default_vis_path"]


@dataclass(frozen=True)
class TrackOptions:
    """Which tracker, from which frame, and what to write."""

    out: Path = opt(..., "tracks.npz to write.", "--out", "-o")
    method: str = opt("d3dpt", "d3dpt (learned), dis or init (baselines).", "--method", "-m")
    weights: Path | None = opt(
        None, "D3D-PT weights: NAME, NAME.safetensors or a folder (default: the shipped weights)."
    )
    init: str = opt("lk", "Sparse initial tracks of D3D-PT: lk (weight-free) or cotracker3 (--init-weights).")
    init_weights: Path | None = opt(
        None, "CoTracker3 checkpoint for --init cotracker3 (scaled_offline.pth, or .safetensors)."
    )
    init_stride: int | None = opt(
        None, "Grid spacing (px) of the sparse initial tracks (default: lk 4, cotracker3 8)."
    )
    query_frame: int = opt(0, "Frame whose every pixel is tracked.", "--query-frame", "-q")
    vis: Path | None = opt(None, "Track visualisation mp4 (default: beside --out as <stem>_vis.mp4).")
    no_vis: bool = opt(False, "Do not write the visualisation video.", "--no-vis")
    vis_stride: int = opt(16, "Grid spacing (px) of the query points drawn in the video.")
    device: str | None = opt(
        None, "cpu, cuda, cuda:1 for D3D-PT (default: cuda if available) and a depth model (cpu)."
    )


@dataclass(frozen=True)
class TrackResult:
    clip: Clip
    tracks: Tracks
    out: Path
    vis: Path | None


def default_vis_path(out: Path) -> Path:
    """``tracks.npz`` → ``tracks_vis.mp4`` in the same folder."""
    return out.with_name(f"{out.stem}_vis.mp4")


def check_track_options(opts: TrackOptions) -> Path | None:
    """Everything about the tracking options that needs no file; returns the visualisation path (or None)."""
    from gsdit.tracking.predictor import INIT_SOURCES  # torch: loaded only when tracking

    method, init = opts.method, opts.init
    if method not in available_methods():
        raise InputError(f"--method {method!r} is unknown; choose one of {', '.join(available_methods())}")
    if opts.weights is not None and method != "d3dpt":
        raise InputError(f"--weights is for --method d3dpt, not {method!r}")
    if method != "d3dpt" and (init != "lk" or opts.init_weights is not None or opts.init_stride is not None):
        raise InputError(f"--init, --init-weights and --init-stride are for --method d3dpt, not {method!r}")
    if init not in INIT_SOURCES:
        raise InputError(f"--init {init!r} is unknown; choose one of {', '.join(INIT_SOURCES)}")
    if init == "cotracker3" and opts.init_weights is None:
        raise InputError("--init cotracker3 needs --init-weights PATH (a CoTracker3 checkpoint)")
    if init != "cotracker3" and opts.init_weights is not None:
        raise InputError("--init-weights goes with --init cotracker3")
    if opts.init_stride is not None and opts.init_stride < 1:
        raise InputError(f"--init-stride must be >= 1, got {opts.init_stride}")
    if opts.vis is not None and opts.no_vis:
        raise InputError("give either --vis PATH or --no-vis, not both")
    if opts.vis_stride < 1:
        raise InputError(f"--vis-stride must be >= 1, got {opts.vis_stride}")
    check_device(opts.device)
    vis = None if opts.no_vis else (opts.vis if opts.vis is not None else default_vis_path(opts.out))
    check_output_file(opts.out, "--out", ".npz")
    if vis is not None:
        check_output_file(vis, "--vis", ".mp4")
        if vis.resolve() == opts.out.resolve():
            raise InputError(f"--vis and --out are the same file: {opts.out}")
    return vis


def _predictor(opts: TrackOptions):
    """The D3D-PT predictor, loaded before any heavy work so a missing weight file fails first."""
    from gsdit.tracking.predictor import D3DPTPredictor  # torch: loaded only when tracking
    from gsdit.tracking.weights import weight_paths

    if opts.weights is not None and not weight_paths(opts.weights)[0].is_file():
        raise InputError(f"--weights not found: {weight_paths(opts.weights)[0]}")
    return D3DPTPredictor.from_pretrained(
        opts.weights,
        device=opts.device,
        init=opts.init,
        init_weights=opts.init_weights,
        init_stride=opts.init_stride,
    )


def track_clip(
    clip_opts: ClipOptions, depth_opts: DepthOptions, opts: TrackOptions, progress=None
) -> TrackResult:
    """Track every pixel of the query frame through the clip and write ``tracks.npz`` (+ a video).

    d3dpt needs depth (``--depth``, the sensor depth of an RGB-D folder, or else the default depth model
    :data:`gsdit.depth.DEFAULT_DEPTH_MODEL`); dis and init use 1 m without it.
    """
    # 1. Arguments that need no file: method, its options, output paths; then the weights.
    check_frames(clip_opts.frames)
    vis = check_track_options(opts)
    predictor = _predictor(opts) if opts.method == "d3dpt" else None
    model = default_depth_model(clip_opts, depth_opts, opts.method == "d3dpt", device=opts.device)
    # 2. The clip and its depth, as `gsdit render` loads them.
    clip = load_source(clip_opts)
    T = clip.num_frames
    if not 0 <= opts.query_frame < T:
        raise InputError(f"--query-frame {opts.query_frame} outside 0..{T - 1} (the clip has {T} frames)")
    clip = with_depth(clip, depth_opts, progress=progress is not None, device=opts.device, model=model)
    if opts.method == "d3dpt" and clip.depth is None:
        raise InputError("method d3dpt needs depth: pass --depth (a file, a PNG folder or a depth model)")
    # 3. Track, draw, and write both files only once everything has succeeded.
    if predictor is not None:
        tracks = predictor.track(clip.frames, clip.depth, clip.K, opts.query_frame, progress=progress)
    else:
        task = progress.add_task(f"track {opts.method}", total=1) if progress is not None else None
        tracks = make_tracker(opts.method, clip.frames, clip.depth, clip.K).track(opts.query_frame)
        if task is not None:
            progress.advance(task)
    if vis is not None:
        task = progress.add_task("draw tracks", total=1) if progress is not None else None
        write_track_video(vis, clip.frames, tracks, clip.fps, stride=opts.vis_stride)
        if task is not None:
            progress.advance(task)
    try:
        save_tracks(tracks, opts.out)
    except BaseException:
        if vis is not None:
            vis.unlink(missing_ok=True)  # written by this run a moment ago
        raise
    return TrackResult(clip, tracks, opts.out, vis)
