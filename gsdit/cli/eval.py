"""``gsdit eval …``: tracking and novel-view benchmarks with tables, JSON reports and plots."""

from __future__ import annotations

from pathlib import Path

import typer

from gsdit.core.seeds import BENCHMARK_SYNTH_FRAMES, BENCHMARK_SYNTH_SIZE, EVAL_NUM_QUERIES
from gsdit.errors import InputError
from gsdit.eval.novel_view import eval_novel_view
from gsdit.eval.report import NovelViewReport, TrackingReport, check_outputs
from gsdit.eval.tracking_runner import eval_tracking
from gsdit.pipeline.sizes import parse_size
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
    json_out: Path | None = typer.Option(
        None, "--json", help="Write the report here (and a PNG beside it; with --dit also NAME.md)."
    ),
    plot: Path | None = typer.Option(
        None, "--plot", help="PNG plot path (with --dit: the contact sheet; default: the JSON's name, .png)."
    ),
    videos: int | None = typer.Option(None, "--videos", help="Synth: evaluate the first N held-out scenes."),
    field: str = typer.Option("depth", "--field", help="Synth: field from per-frame 'depth' or 'tracks'."),
    tracks: str = typer.Option("gt", "--tracks", help="Synth --field tracks: gt, dis or init tracks."),
    degrees: float = typer.Option(30.0, "--degrees", help="Arcball angle (the paper uses 30)."),
    stride: int = typer.Option(4, "--stride", help="RGB-D: evaluate every STRIDE-th recorded frame."),
    frames: int | None = typer.Option(
        None,
        "--frames",
        help="Synth: frames per scene (default 24; with --dit 8k+1, default the DiT's native count); "
        "RGB-D: use only the first N frames.",
    ),
    size: str | None = typer.Option(
        None,
        "--size",
        help="Synth: square frame size (default 256); with --dit HEIGHTxWIDTH, multiples of 16 (default the "
        "DiT's native size).",
    ),
    backend: str = typer.Option("auto", "--backend", help="Rasterizer backend."),
    references: str | None = typer.Option(
        None, "--references", help="Multi-reference field: auto, N or frames i,j,k (synth: with --tracks)."
    ),
    dit: str | None = typer.Option(
        None,
        "--dit",
        help="Evaluate repair: GS-DiT checkpoint folder or hub id, or 'none' (guidance and Telea only). "
        "Scores the raw guidance, its Telea inpainting and the GS-DiT video over all / covered / hole "
        "pixels.",
    ),
    directions: str | None = typer.Option(
        None, "--directions", help="With --dit: arcball directions, 'all' (default) or e.g. left,up."
    ),
    steps: int | None = typer.Option(None, "--steps", help="With --dit: denoising steps (default 50)."),
    guidance_scale: float | None = typer.Option(
        None, "--guidance-scale", help="With --dit: classifier-free guidance weight (default 6)."
    ),
    seed: int | None = typer.Option(
        None,
        "--seed",
        help="With --dit: base generator seed (default 0; run uses seed + 8·scene + direction).",
    ),
    prompt: str | None = typer.Option(
        None, "--prompt", help="With --dit: one prompt for every scene (default: each scene's caption)."
    ),
    device: str | None = typer.Option(
        None, "--device", help="With --dit: torch device (default CUDA if any)."
    ),
    dtype: str | None = typer.Option(
        None, "--dtype", help="With --dit: float32, bfloat16 or float16 (default bf16 on CUDA, fp32 on CPU)."
    ),
    offload: str | None = typer.Option(None, "--offload", help="With --dit: none, model or sequential."),
    telea_radius: int | None = typer.Option(
        None, "--telea-radius", help="With --dit: Telea inpainting radius in pixels (default 3)."
    ),
) -> None:
    """Render the pseudo 4D Gaussian field into ground-truth novel views and score PSNR / SSIM / LPIPS.

    With --dit (synth only): the repair evaluation on held-out scenes at the DiT's size — raw guidance,
    OpenCV Telea inpainting and the GS-DiT video in one table (JSON, markdown, contact sheet).
    """
    if data == "synth" and path is not None:
        raise InputError(f"--data synth takes no PATH, got {path}")
    repair_only = {
        "--directions": directions, "--steps": steps, "--guidance-scale": guidance_scale, "--seed": seed,
        "--prompt": prompt, "--device": device, "--dtype": dtype, "--offload": offload,
        "--telea-radius": telea_radius,
    }  # fmt: skip
    if dit is not None:
        if data != "synth":
            raise InputError(f"--dit evaluates repair on --data synth only, got --data {data}")
        _repair(
            dit,
            json_out,
            plot,
            videos,
            field,
            tracks,
            degrees,
            frames,
            size,
            backend,
            references,
            repair_only,
        )
        return
    given = [flag for flag, v in repair_only.items() if v is not None]
    if given:
        raise InputError(f"{given[0]} is an option of the repair evaluation: pass --dit PATH (or --dit none)")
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
            size=_square_size(size),
            references=references,
        )
    _finish(report, json_out, plot)


def _square_size(text: str | None) -> int:
    """The field-only protocol's --size: one number (a square frame), default 256."""
    if text is None:
        return BENCHMARK_SYNTH_SIZE
    try:
        return int(text)
    except ValueError:
        raise InputError(
            f"--size must be one number (a square frame) for the field-only protocol, got {text!r}; "
            "HEIGHTxWIDTH goes with --dit"
        ) from None


def _repair(dit, json_out, plot, videos, field, tracks, degrees, frames, size, backend, references, opts):
    """``novel-view --dit``: the repair evaluation (gsdit.eval.repair), its table, JSON, markdown, sheet."""
    from gsdit.eval.repair import TELEA_RADIUS, eval_repair
    from gsdit.eval.repair_report import check_repair_outputs

    hw = None
    if size is not None:
        hw = (int(size), int(size)) if size.strip().isdigit() else parse_size(size)
    check_repair_outputs(json_out, plot)

    def opt(flag, default):
        return default if opts[flag] is None else opts[flag]

    with make_progress() as progress:
        report = eval_repair(
            None if dit.strip().lower() == "none" else dit,
            num_videos=videos,
            directions=opts["--directions"],
            degrees=degrees,
            field=field,
            tracks_method=tracks,
            references=references,
            size=hw,
            frames=frames,
            steps=opt("--steps", 50),
            guidance_scale=opt("--guidance-scale", 6.0),
            seed=opt("--seed", 0),
            prompt=opts["--prompt"],
            device=opts["--device"],
            dtype=opts["--dtype"],
            offload=opt("--offload", "none"),
            backend=backend,
            telea_radius=opt("--telea-radius", TELEA_RADIUS),
            progress=progress,
        )
    console.print(report.table())
    if json_out is not None:
        written = report.write(json_out, plot)
        console.print("wrote " + ", ".join(str(p) for p in written))
    elif plot is not None:
        console.print(f"wrote {report.save_sheet(plot)}")
    console.print(f"done in {report.seconds:.1f} s")
