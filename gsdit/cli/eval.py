"""``gsdit eval …``: tracking and novel-view benchmarks with tables, JSON reports and plots."""

from __future__ import annotations

from pathlib import Path

import typer

from gsdit.core.seeds import BENCHMARK_SYNTH_FRAMES, EVAL_NUM_QUERIES
from gsdit.errors import InputError
from gsdit.eval.novel_view import eval_novel_view
from gsdit.eval.report import NovelViewReport, TrackingReport, check_outputs
from gsdit.eval.tracking_runner import eval_tracking
from gsdit.utils.progress import console, make_progress

__all__ = ["eval_app"]

eval_app = typer.Typer(
    help="Benchmarks: point tracking (TAP-Vid, TAPVid-3D metrics) and novel views.", no_args_is_help=True
)


def _finish(report: TrackingReport | NovelViewReport, json_out: Path | None, plot: Path | None) -> None:
    console.print(report.table())
    if json_out is not None:
        png = report.write(json_out, plot)
        console.print(f"wrote {json_out} and {png}")
    elif plot is not None:
        report.save_plot(plot)
        console.print(f"wrote {plot}")
    console.print(f"done in {report.seconds:.1f} s")


@eval_app.command("tracking")
def tracking(
    method: str = typer.Option(..., "--method", "-m", help="Tracker: dis, init (baselines) or d3dpt."),
    data: str = typer.Option(..., "--data", help="synth | rgbd | tapvid PATH | tapvid3d PATH."),
    path: Path | None = typer.Argument(
        None,
        help="Data path: TAP-Vid pickle, TAPVid-3D npz/folder, or RGB-D folder (default ../shared/data).",
    ),
    json_out: Path | None = typer.Option(None, "--json", help="Write the report here (and a PNG beside it)."),
    plot: Path | None = typer.Option(None, "--plot", help="PNG plot path (default: the JSON's name, .png)."),
    videos: int | None = typer.Option(None, "--videos", help="Evaluate only the first N videos / clips."),
    queries: int | None = typer.Option(
        None, "--queries", help="Query points per video (dense ground truth)."
    ),
    scaling: str = typer.Option("median", "--scaling", help="TAPVid-3D scaling of the prediction."),
    frames: int = typer.Option(24, "--frames", help="Synth: frames per held-out video (benchmark: 24)."),
    size: int = typer.Option(256, "--size", help="Synth: square frame size (benchmark: 256)."),
    weights: Path | None = typer.Option(
        None, "--weights", help="d3dpt: weight file (default: the shipped weights/d3dpt-cpu-small)."
    ),
) -> None:
    """Track a benchmark with METHOD and report 2D TAP-Vid and 3D TAPVid-3D metrics."""
    if data in ("synth",) and path is not None:
        raise InputError(f"--data synth takes no PATH, got {path}")
    if path is not None and not path.exists():
        raise InputError(f"data path not found: {path}")
    check_outputs(json_out, plot)
    options = {} if weights is None else {"weights": weights}
    with make_progress() as progress:
        report = eval_tracking(
            method,
            data,
            path=path,
            num_videos=videos,
            num_queries=EVAL_NUM_QUERIES if queries is None else queries,
            scaling=scaling,
            progress=progress,
            frames=frames,
            size=size,
            **options,
        )
    _finish(report, json_out, plot)


@eval_app.command("novel-view")
def novel_view(
    data: str = typer.Option("synth", "--data", help="synth (arcball protocol) | rgbd (recorded cameras)."),
    path: Path | None = typer.Argument(None, help="RGB-D folder (default ../shared/data/rgbd-7scenes)."),
    json_out: Path | None = typer.Option(None, "--json", help="Write the report here (and a PNG beside it)."),
    plot: Path | None = typer.Option(None, "--plot", help="PNG plot path (default: the JSON's name, .png)."),
    videos: int | None = typer.Option(None, "--videos", help="Synth: evaluate the first N held-out scenes."),
    field: str = typer.Option("depth", "--field", help="Synth: field from per-frame 'depth' or 'tracks'."),
    tracks: str = typer.Option("gt", "--tracks", help="Synth --field tracks: gt, dis or init tracks."),
    degrees: float = typer.Option(30.0, "--degrees", help="Arcball angle (the paper uses 30)."),
    stride: int = typer.Option(4, "--stride", help="RGB-D: evaluate every STRIDE-th recorded frame."),
    frames: int | None = typer.Option(
        None, "--frames", help="Synth: frames per scene (default 24); RGB-D: use only the first N frames."
    ),
    size: int = typer.Option(256, "--size", help="Synth: square frame size (benchmark: 256)."),
    backend: str = typer.Option("auto", "--backend", help="Rasterizer backend."),
    references: str | None = typer.Option(
        None, "--references", help="Multi-reference field: auto, N or frames i,j,k (synth: with --tracks)."
    ),
) -> None:
    """Render the pseudo 4D Gaussian field into ground-truth novel views and score PSNR / SSIM / LPIPS."""
    if data == "synth" and path is not None:
        raise InputError(f"--data synth takes no PATH, got {path}")
    check_outputs(json_out, plot)
    with make_progress() as progress:
        report = eval_novel_view(
            data,
            path=path,
            num_videos=videos,
            field=field,
            tracks_method=tracks,
            degrees=degrees,
            rgbd_stride=stride,
            rgbd_frames=frames,
            backend=backend,
            progress=progress,
            frames=BENCHMARK_SYNTH_FRAMES if frames is None else frames,
            size=size,
            references=references,
        )
    _finish(report, json_out, plot)
