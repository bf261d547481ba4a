"""``gsdit eval …``: tracking and novel-view benchmarks with tables, JSON reports and plots."""

from __future__ import annotations

from pathlib import Path

import typer

from gsdit.errors import InputError
from gsdit.utils.progress import console, make_progress

__all__ = ["eval_app"]

eval_app = typer.Typer(
    help="Benchmarks: point tracking (TAP-Vid, TAPVid-3D metrics) and novel views.", no_args_is_help=True
)


def _finish(report: dict, json_out: Path | None, plot: Path | None, table) -> None:
    from gsdit.eval.protocols import write_report

    console.print(table)
    if json_out is not None:
        png = write_report(report, json_out, plot)
        console.print(f"wrote {json_out} and {png}")
    elif plot is not None:
        from gsdit.eval.protocols import plot_novel_view, plot_tracking

        if report["format"] == "gsdit-eval-tracking":
            plot_tracking([report], plot)
        else:
            plot_novel_view(report, plot)
        console.print(f"wrote {plot}")
    console.print(f"done in {report['seconds']:.1f} s")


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
    from gsdit.core.seeds import EVAL_NUM_QUERIES
    from gsdit.eval.protocols import eval_tracking, tracking_table
    from gsdit.eval.tapvid3d import SCALINGS

    if scaling not in SCALINGS or scaling == "local_neighborhood":
        raise InputError(
            f"--scaling must be one of {', '.join(s for s in SCALINGS if s != 'local_neighborhood')}"
        )
    if data in ("synth",) and path is not None:
        raise InputError(f"--data synth takes no PATH, got {path}")
    if path is not None and not path.exists():
        raise InputError(f"data path not found: {path}")
    options = {}
    if weights is not None:
        if method != "d3dpt":
            raise InputError(f"--weights is for --method d3dpt, not {method!r}")
        options["weights"] = weights
    with make_progress() as progress:
        report = eval_tracking(
            method,
            data,
            path=path,
            num_videos=videos,
            num_queries=queries or EVAL_NUM_QUERIES,
            scaling=scaling,
            progress=progress,
            frames=frames,
            size=size,
            **options,
        )
    _finish(report, json_out, plot, tracking_table(report))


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
) -> None:
    """Render the pseudo 4D Gaussian field into ground-truth novel views and score PSNR / SSIM / LPIPS."""
    from gsdit.eval.protocols import eval_novel_view, novel_view_table

    if data == "synth" and path is not None:
        raise InputError(f"--data synth takes no PATH, got {path}")
    if tracks not in ("gt", "dis", "init"):
        raise InputError(f"--tracks must be gt, dis or init, got {tracks!r}")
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
            frames=frames or 24,
            size=size,
        )
    _finish(report, json_out, plot, novel_view_table(report))
