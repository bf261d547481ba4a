"""``gsdit track``: dense tracks of every query-frame pixel of a video (:mod:`gsdit.pipeline.track`)."""

from __future__ import annotations

import time

from gsdit.cli.options import grouped
from gsdit.pipeline.options import ClipOptions, DepthOptions
from gsdit.pipeline.track import TrackOptions, track_clip
from gsdit.utils.progress import console, make_progress

__all__ = ["track_cmd"]


@grouped
def track_cmd(clip: ClipOptions, depth: DepthOptions, opts: TrackOptions) -> None:
    """Track every pixel of the query frame of VIDEO through the clip and save tracks.npz (+ a video).

    d3dpt needs depth: --depth, or the sensor depth of an RGB-D folder; dis and init use 1 m without it.
    """
    t0 = time.perf_counter()
    with make_progress() as progress:
        res = track_clip(clip, depth, opts, progress=progress)
    seconds = time.perf_counter() - t0
    T, H, W = res.tracks.shape
    q = opts.query_frame
    others = [t for t in range(T) if t != q]
    seen = float(res.tracks.visible[others].mean()) if others else 1.0
    last = float(res.tracks.visible[T - 1].mean())
    console.print(
        f"track: {opts.method} on {T}x{H}x{W} (TxHxW) from query frame {q}: "
        f"visible {100 * seen:.1f}% of point-frames, {100 * last:.1f}% in the last frame; "
        f"{seconds:.1f} s in all",
        highlight=False,
    )
    console.print(f"  tracks: {res.out}", highlight=False)
    if res.vis is not None:
        console.print(f"  video:  {res.vis}", highlight=False)
