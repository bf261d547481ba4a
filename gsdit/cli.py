"""The ``gsdit`` command line: one typer app.

Every command turns bad input into ``error: <one line>`` on stderr and exit code 2, and writes its
outputs atomically (nothing half-written is left behind).
"""

from __future__ import annotations

import inspect
import logging
import sys
import time
import typing
from enum import Enum
from pathlib import Path

import numpy as np
import typer

from gsdit.commands import eval_app, synth_app
from gsdit.commands.track_cmd import TRACK_OPTIONS, track_command
from gsdit.core.depth import valid_depth
from gsdit.errors import InputError
from gsdit.utils.overrides import parse_overrides
from gsdit.utils.progress import console, err_console, make_progress

__all__ = ["app", "main"]

log = logging.getLogger("gsdit")

app = typer.Typer(
    name="gsdit",
    help="Re-shoot a monocular video with new cameras through pseudo 4D Gaussian fields (GS-DiT).",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)
trajectory_app = typer.Typer(
    help="Camera trajectories: presets and trajectory.json files.", no_args_is_help=True
)
app.add_typer(trajectory_app, name="trajectory")
train_app = typer.Typer(help="Training: GS-DiT and the D3D-PT tracker.", no_args_is_help=True)
app.add_typer(train_app, name="train")
dit_app = typer.Typer(
    help="GS-DiT data: cache VAE latents and T5 embeddings of training pairs.", no_args_is_help=True
)
app.add_typer(dit_app, name="dit")
app.add_typer(eval_app, name="eval")
app.add_typer(synth_app, name="synth")


class FieldFrom(str, Enum):
    depth = "depth"
    tracks = "tracks"


class Backend(str, Enum):
    auto = "auto"
    cpu = "cpu"
    torch = "torch"
    gsplat = "gsplat"


def parse_size(text: str | None) -> tuple[int, int] | None:
    """'320x512' → (320, 512) as (height, width)."""
    if text is None:
        return None
    try:
        h, w = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise InputError(f"--size must be HEIGHTxWIDTH such as 320x512, got {text!r}") from None
    if h <= 0 or w <= 0:
        raise InputError(f"--size must be positive, got {text!r}")
    return h, w


def subject_depth(depth: np.ndarray) -> float:  # depth [H, W]
    """The depth of the subject: the median valid depth of the central third of the frame."""
    H, W = depth.shape
    centre = depth[H // 3 : H - H // 3, W // 3 : W - W // 3]
    valid = centre[valid_depth(centre)]
    if valid.size == 0:
        valid = depth[valid_depth(depth)]
    if valid.size == 0:
        raise InputError("depth has no valid value to place the subject (dolly zoom)")
    return float(np.median(valid))


def build_trajectories(specs: list[str], clip) -> list:
    """Parse every ``--trajectory`` (presets, files, or ``input`` = the clip's own cameras)."""
    from gsdit.camera import Trajectory, make_trajectory

    d0 = subject_depth(clip.depth[0]) if clip.depth is not None else None
    out = []
    for spec in specs:
        if spec == "input":
            if clip.c2w is None:
                raise InputError("--trajectory input needs a posed clip (an RGB-D folder or --poses)")
            out.append(Trajectory(c2w=clip.c2w.copy(), mode="global", name="input"))
            continue
        out.append(make_trajectory(spec, clip.num_frames, clip.K, clip.width, clip.height, subject_depth=d0))
    return out


def _setup_logging(verbose: bool) -> None:
    from rich.logging import RichHandler

    logging.basicConfig(
        level=logging.DEBUG if verbose else logging.INFO,
        format="%(message)s",
        handlers=[RichHandler(console=err_console, show_path=False, show_time=False)],
        force=True,
    )
    for noisy in ("numba", "matplotlib", "PIL", "urllib3", "httpx", "filelock"):
        logging.getLogger(noisy).setLevel(logging.WARNING)


@app.callback()
def _root(verbose: bool = typer.Option(False, "--verbose", "-v", help="Debug logging.")) -> None:
    _setup_logging(verbose)


@app.command()
def demo(
    out: Path = typer.Option(Path("outputs/demo"), "--out", help="Output folder."),
    seed: int = typer.Option(0, help="Seed of the synthetic scene."),
    frames: int = typer.Option(49, help="Number of frames (the paper uses 49)."),
    size: str = typer.Option("320x512", help="HEIGHTxWIDTH (the paper uses 320x512)."),
    dolly: float = typer.Option(0.4, help="Dolly-zoom fraction of the subject distance."),
    backend: Backend = typer.Option(Backend.auto, help="Rasterizer backend."),
    overwrite: bool = typer.Option(False, help="Replace a non-gsdit output folder."),
) -> None:
    """Re-shoot a synthetic dynamic scene with the 8 arcball cameras of the paper plus a dolly zoom."""
    from gsdit.camera import ARCBALL_DIRECTIONS, make_trajectory
    from gsdit.field import from_depth
    from gsdit.reshoot import reshoot
    from gsdit.synth import make_scene, render_scene, scene_clip

    t0 = time.perf_counter()
    h, w = parse_size(size)
    with make_progress() as progress:
        # 1. The scene, ray cast exactly: frames, metric depth, K, poses, object masks.
        task = progress.add_task("synthesise scene", total=1)
        scene = make_scene(seed=seed, num_frames=frames, height=h, width=w)
        clip = scene_clip(scene, render_scene(scene))
        progress.advance(task)
        # 2. The pseudo 4D Gaussian field from per-frame depth lifting.
        field = from_depth(clip.frames, clip.depth, clip.K)
        # 3. The paper's evaluation cameras: arcball in 8 directions (30°), and a dolly zoom.
        d0 = subject_depth(clip.depth[0])
        specs = [f"arcball:{d}" for d in ARCBALL_DIRECTIONS] + [f"dolly-zoom:{dolly}"]
        trajs = [make_trajectory(s, frames, clip.K, w, h, subject_depth=d0) for s in specs]
        # 4. Render every camera and write the output folder.
        result = reshoot(
            clip, field, trajs, out, backend=backend.value, progress=progress, overwrite=overwrite
        )
    _print_cameras(result)
    console.print(
        f"demo: {len(result.cameras)} cameras written to {out}/ in {time.perf_counter() - t0:.1f} s"
    )


def _print_cameras(result) -> None:
    from rich.table import Table

    table = Table(title=f"cameras → {result.out_dir}")
    table.add_column("camera")
    table.add_column("coverage", justify="right")
    table.add_column("seconds", justify="right")
    for cam in result.cameras:
        table.add_row(cam.name, f"{cam.coverage:.3f}", f"{cam.seconds:.1f}")
    console.print(table)


def _load_source_clip(
    video: Path,
    frames: int | None,
    stride: int,
    start: int,
    size: str | None,
    resize_mode: str,
    fps: float | None,
    fov: float | None,
    intrinsics: Path | None,
    pattern: str | None,
):
    """A clip from a video, a frame folder or a posed RGB-D folder (with its sensor depth and poses)."""
    from gsdit.io.rgbd import is_rgbd_folder, load_rgbd_folder
    from gsdit.io.video import load_clip

    if not video.exists():
        raise InputError(f"input video not found: {video}")
    if is_rgbd_folder(video) and pattern is None:
        if size is not None:
            raise InputError(
                "--size is not supported for RGB-D folders (their depth and K are used as recorded)"
            )
        return load_rgbd_folder(video, max_frames=frames, stride=stride, start=start)
    return load_clip(
        video,
        max_frames=frames,
        stride=stride,
        start=start,
        size=parse_size(size),
        resize_mode=resize_mode,
        fps=fps,
        K=intrinsics,
        fov=fov,
        pattern=pattern,
    )


def _edit_mask(path: Path, clip) -> np.ndarray:
    """[T, H, W] bool object mask from a folder of mask images or a .npy/.npz array."""
    from gsdit.io.frames import read_masks
    from gsdit.io.preprocess import Geometry

    if not path.exists():
        raise InputError(f"--edit-mask not found: {path}")
    if path.is_dir():
        meta = clip.meta or {}
        geo = Geometry.from_dict(meta["geometry"]) if "geometry" in meta else None
        return read_masks(path, indices=meta.get("frame_indices"), geometry=geo)
    try:
        m = np.load(path)
        m = m[m.files[0]] if hasattr(m, "files") else m
    except (OSError, ValueError) as e:
        raise InputError(f"cannot read --edit-mask {path}: {e}") from None
    m = np.asarray(m).astype(bool)
    if m.shape not in ((clip.height, clip.width), (clip.num_frames, clip.height, clip.width)):
        raise InputError(
            f"--edit-mask {path.name} has shape {m.shape}, the clip is "
            f"{clip.num_frames}x{clip.height}x{clip.width}"
        )
    return m


def _render_job(
    video: Path = typer.Argument(
        ..., help="Video file, folder of frames, or RGB-D folder (7-Scenes layout)."
    ),
    trajectory: list[str] = typer.Option(
        ...,
        "--trajectory",
        "-t",
        help="Camera: a preset (arcball:left, dolly-zoom:0.4, ...), input, or a JSON.",
    ),
    out: Path = typer.Option(..., "--out", "-o", help="Output folder."),
    depth: str | None = typer.Option(
        None, help="Depth: .npy/.npz [T,H,W] metres, a folder of 16-bit PNGs, or a transformers model dir/id."
    ),
    depth_scale: float | None = typer.Option(None, help="Metres per depth unit (16-bit PNG default: 0.001)."),
    depth_pattern: str | None = typer.Option(None, help="Glob for depth files in a folder (default *.png)."),
    median_depth: float = typer.Option(2.0, help="Median depth (m) of frame 0 for relative depth models."),
    field_from: FieldFrom = typer.Option(
        FieldFrom.depth, help="Build the field from per-frame depth or tracks."
    ),
    tracks: Path | None = typer.Option(None, help="tracks.npz for --field-from tracks."),
    static_frame: int | None = typer.Option(
        None, help="Lift only this frame and hold it static in the world (posed clips: novel views)."
    ),
    drop_occluded: bool = typer.Option(
        False, help="Track fields: hide points while the tracks say occluded."
    ),
    frames: int | None = typer.Option(None, "--frames", "-n", help="Take at most N frames."),
    stride: int = typer.Option(1, help="Take every STRIDE-th frame."),
    start: int = typer.Option(0, help="First source frame."),
    size: str | None = typer.Option(None, help="Resize and centre-crop to HEIGHTxWIDTH, e.g. 320x512."),
    resize_mode: str = typer.Option("crop", help="crop (keep aspect, centre crop), resize, or pad."),
    pattern: str | None = typer.Option(None, help="Glob for frame files in a folder (e.g. '*.color.jpg')."),
    fps: float | None = typer.Option(None, help="Frame rate of a frame folder (default 24)."),
    fov: float | None = typer.Option(None, help="Horizontal field of view in degrees (default 60)."),
    intrinsics: Path | None = typer.Option(
        None, help="Intrinsics file (3x3 text, JSON or npy) of the source."
    ),
    poses: Path | None = typer.Option(
        None, help="Camera-to-world poses [T,4,4] (npy, txt, or *.pose.txt folder)."
    ),
    scale_px: float = typer.Option(0.6, help="Gaussian standard deviation in source pixels."),
    opacity: float = typer.Option(1.0, help="Gaussian opacity."),
    edit_mask: Path | None = typer.Option(None, help="Object mask (folder of PNGs or npy) to move rigidly."),
    edit_rotate: float = typer.Option(
        0.0, help="Rotate the masked object by DEG about its centroid (ramped)."
    ),
    edit_axis: str = typer.Option(
        "y", help="Rotation axis: x, y (vertical), z (optical axis) or 'ax,ay,az'."
    ),
    edit_translate: str = typer.Option(
        "0,0,0", help="Translate the masked object by 'x,y,z' metres (ramped)."
    ),
    edit_start: int = typer.Option(0, help="First frame of the edit ramp."),
    edit_end: int | None = typer.Option(None, help="Last frame of the edit ramp (default: last frame)."),
    save_field_npz: bool = typer.Option(False, "--save-field", help="Also write field.npz."),
    ply: bool = typer.Option(False, "--ply", help="Also write the field at frame 0 as a 3DGS .ply."),
    backend: Backend = typer.Option(Backend.auto, help="Rasterizer backend."),
    overwrite: bool = typer.Option(False, help="Replace a non-gsdit output folder."),
    check_clip=None,
):
    """Render one pseudo 4D Gaussian field of VIDEO along every --trajectory (multi-camera shooting)."""
    from gsdit.field import (
        RigidEdit,
        apply_rigid_edit,
        export_ply,
        from_depth,
        from_reference_frame,
        from_tracks,
        save_field,
    )
    from gsdit.field.edit import parse_axis, parse_vector
    from gsdit.io.rgbd import load_poses
    from gsdit.reshoot import check_output_dir, reshoot

    t0 = time.perf_counter()
    check_output_dir(out, overwrite)
    # 1. The clip: frames, K, optional poses and sensor depth.
    clip = _load_source_clip(video, frames, stride, start, size, resize_mode, fps, fov, intrinsics, pattern)
    if check_clip is not None:
        check_clip(clip)
    if poses is not None:
        c2w = load_poses(poses)
        idx = (clip.meta or {}).get("frame_indices")
        if idx is not None and len(c2w) > max(idx):
            c2w = c2w[idx]
        if len(c2w) != clip.num_frames:
            raise InputError(f"--poses has {len(c2w)} poses, the clip has {clip.num_frames} frames")
        clip = clip.with_(c2w=c2w)
    edit = None
    if edit_mask is not None:
        edit = RigidEdit(
            rotation_deg=edit_rotate,
            axis=parse_axis(edit_axis),
            translation=parse_vector(edit_translate, "--edit-translate"),
            start=edit_start,
            end=edit_end,
        )
        edit.ramp(clip.num_frames)  # validate the ramp before any heavy work
        mask = _edit_mask(edit_mask, clip)
    with make_progress() as progress:
        # 2. Depth: files, a model, or the clip's own sensor depth.
        if depth is not None:
            from gsdit.depth import load_depth

            clip = clip.with_(
                depth=load_depth(
                    depth,
                    clip,
                    scale=depth_scale,
                    pattern=depth_pattern,
                    median_depth=median_depth,
                    progress=True,
                )
            )
        if field_from is FieldFrom.depth and clip.depth is None:
            raise InputError("no depth: pass --depth (a file, a PNG folder or a depth model)")
        # 3. The cameras (validated before rendering).
        trajs = build_trajectories(trajectory, clip)
        # 4. The field.
        if field_from is FieldFrom.tracks:
            from gsdit.tracking import load_tracks

            if tracks is None:
                raise InputError("--field-from tracks needs --tracks tracks.npz")
            tr = load_tracks(tracks)
            if tr.shape != (clip.num_frames, clip.height, clip.width):
                raise InputError(
                    f"--tracks {tracks.name} is {tr.shape}, the clip is "
                    f"{(clip.num_frames, clip.height, clip.width)}"
                )
            field = from_tracks(
                tr, clip.frames, K=clip.K, scale_px=scale_px, opacity=opacity, keep_occluded=not drop_occluded
            )
        elif static_frame is not None:
            field = from_reference_frame(
                clip.frames,
                clip.depth,
                clip.K,
                clip.c2w,
                reference=static_frame,
                scale_px=scale_px,
                opacity=opacity,
            )
        else:
            field = from_depth(clip.frames, clip.depth, clip.K, scale_px=scale_px, opacity=opacity)
        if edit is not None:
            if field.source == "tracks" and mask.ndim == 3:
                # Track fields: Gaussian n is the same point at every time; select on the reference frame.
                mask = mask[tr.query_frame if field_from is FieldFrom.tracks else static_frame]
            field = apply_rigid_edit(field, mask, edit)
        # 5. Render every camera and write the outputs.
        result = reshoot(
            clip, field, trajs, out, backend=backend.value, progress=progress, overwrite=overwrite
        )
    if save_field_npz:
        save_field(field, out / "field.npz")
    if ply:
        export_ply(field, out / "field_t0.ply", t=0)
    return clip, result, t0


# The options of `_render_job` that load a clip and its depth: `track` takes these from it.
CLIP_OPTIONS = (
    "video",
    "depth",
    "depth_scale",
    "depth_pattern",
    "median_depth",
    "frames",
    "stride",
    "start",
    "size",
    "resize_mode",
    "pattern",
    "fps",
    "fov",
    "intrinsics",
)


def _as_command(func, source, extra: tuple[tuple, ...] = (), only: tuple[str, ...] | None = None):
    """Give ``func(**options)`` the CLI options of ``source`` (without its internal hooks; only those named
    in ``only`` when given) plus ``extra`` (``(name, type, typer.Option)`` triples).

    typer reads parameters from ``__signature__`` and their types from ``__annotations__``.
    """
    hints = typing.get_type_hints(source)
    params = [
        p.replace(annotation=hints[n])
        for n, p in inspect.signature(source).parameters.items()
        if n != "check_clip" and (only is None or n in only)
    ]
    params += [
        inspect.Parameter(n, inspect.Parameter.KEYWORD_ONLY, default=d, annotation=a) for n, a, d in extra
    ]
    func.__signature__ = inspect.Signature(params)
    func.__annotations__ = {p.name: p.annotation for p in params}
    return func


def render(**options) -> None:
    """Render one pseudo 4D Gaussian field of VIDEO along every --trajectory (multi-camera shooting)."""
    clip, result, t0 = _render_job(**options)
    _print_cameras(result)
    console.print(
        f"render: {len(result.cameras)} cameras written to {result.out_dir}/ "
        f"in {time.perf_counter() - t0:.1f} s"
    )


app.command()(_as_command(render, _render_job))

_GENERATE_OPTIONS = (
    (
        "dit",
        str,
        typer.Option(..., help="GS-DiT checkpoint dir or hub id (or a CogVideoX base: widened, untrained)."),
    ),
    ("prompt", str, typer.Option("", help="Text prompt (default: empty).")),
    ("negative_prompt", str | None, typer.Option(None, help="Negative prompt for classifier-free guidance.")),
    ("steps", int, typer.Option(50, help="Denoising steps.")),
    (
        "guidance_scale",
        float,
        typer.Option(6.0, help="CFG weight on the text; the render conditions both branches."),
    ),
    ("seed", int, typer.Option(0, help="Seed (camera i uses seed + i).")),
    (
        "offload",
        str,
        typer.Option("none", help="CPU offload: none, model (24 GB cards, with --vae-tiling), sequential."),
    ),
    ("vae_tiling", bool, typer.Option(False, help="Decode the VAE in spatial tiles (lower peak memory).")),
    ("vae_slicing", bool, typer.Option(False, help="Decode the VAE one video at a time.")),
    ("device", str | None, typer.Option(None, help="cpu, cuda, cuda:1 (default: cuda if available).")),
    ("dtype", str | None, typer.Option(None, help="float32, bfloat16 (default: bfloat16 on CUDA).")),
)


def check_generate_clip(clip) -> None:
    """GS-DiT's VAE needs 8k+1 frames (4 frames a latent, an even latent count), sizes divisible by 16."""
    T, H, W = clip.num_frames, clip.height, clip.width
    if (T - 1) % 8 != 0:
        raise InputError(
            f"GS-DiT needs 8k+1 frames (9, 17, ..., 49); the clip has {T}: "
            f"pass --frames {8 * ((T - 1) // 8) + 1}"
        )
    if H % 16 or W % 16:
        raise InputError(
            f"GS-DiT needs a height and width divisible by 16; the clip is {H}x{W}: pass --size 320x512"
        )


def generate(**options) -> None:
    """Render VIDEO along every --trajectory and repair each guidance video with GS-DiT."""
    from gsdit.dit.generate import generate_from_guidance, load_pipeline
    from gsdit.io.atomic import atomic_path
    from gsdit.io.contact_sheet import save_contact_sheet
    from gsdit.io.video import read_video, write_video

    dit = {name: options.pop(name) for name, _, _ in _GENERATE_OPTIONS}
    # 1. The weights first: a missing checkpoint fails before minutes of rendering.
    pipe = load_pipeline(
        dit["dit"],
        device=dit["device"],
        dtype=dit["dtype"],
        offload=dit["offload"],
        vae_tiling=dit["vae_tiling"],
        vae_slicing=dit["vae_slicing"],
    )
    # 2. The guidance videos (the output folder of `gsdit render`).
    clip, result, t0 = _render_job(**options, check_clip=check_generate_clip)
    # 3. GS-DiT on every camera, written next to its guidance video.
    rows = [("input", clip.frames)]
    with make_progress() as progress:
        task = progress.add_task("GS-DiT", total=len(result.cameras))
        for i, cam in enumerate(result.cameras):
            guidance, _ = read_video(cam.folder / "guidance.mp4")
            (video,) = generate_from_guidance(
                [guidance[:, : clip.height, : clip.width]],
                dit["dit"],
                prompt=dit["prompt"],
                num_inference_steps=dit["steps"],
                guidance_scale=dit["guidance_scale"],
                seed=dit["seed"] + i,
                negative_prompt=dit["negative_prompt"],
                pipe=pipe,
            )
            write_video(cam.folder / "generated.mp4", video, clip.fps)
            rows += [(f"{cam.name} (render)", guidance), (f"{cam.name} (GS-DiT)", video)]
            progress.advance(task)
    with atomic_path(result.out_dir / "generated_contact_sheet.png") as tmp:
        save_contact_sheet(tmp, rows)
    _print_cameras(result)
    console.print(
        f"generate: {len(result.cameras)} cameras written to {result.out_dir}/ "
        f"in {time.perf_counter() - t0:.1f} s"
    )


app.command()(_as_command(generate, _render_job, _GENERATE_OPTIONS))
app.command("track")(_as_command(track_command, _render_job, TRACK_OPTIONS, only=CLIP_OPTIONS))


@app.command("depth")
def depth_cmd(
    video: Path = typer.Argument(..., help="Video file or folder of frames."),
    model: str = typer.Option(
        ..., "--model", "-m", help="transformers depth model: local directory or hub id."
    ),
    out: Path = typer.Option(
        ..., "--out", "-o", help="depth.npz / depth.npy, or a folder for 16-bit PNGs (mm)."
    ),
    frames: int | None = typer.Option(None, "--frames", "-n", help="Take at most N frames."),
    stride: int = typer.Option(1, help="Take every STRIDE-th frame."),
    start: int = typer.Option(0, help="First source frame."),
    size: str | None = typer.Option(None, help="Resize and centre-crop to HEIGHTxWIDTH first."),
    pattern: str | None = typer.Option(None, help="Glob for frame files in a folder."),
    kind: str = typer.Option("auto", help="auto, metric, relative-disparity or relative-depth."),
    median_depth: float = typer.Option(2.0, help="Median depth (m) of frame 0 for relative models."),
    device: str = typer.Option("cpu", help="cpu, cuda, cuda:1, ..."),
    batch_size: int = typer.Option(4, help="Frames per model call."),
) -> None:
    """Estimate metric depth for every frame with a depth model and save it for `gsdit render --depth`."""
    from gsdit.depth import load_depth, save_depth
    from gsdit.io.video import load_clip

    if not video.exists():
        raise InputError(f"input video not found: {video}")
    if out.suffix.lower() not in (".npz", ".npy", ""):
        raise InputError(f"--out {out.name} must be .npz, .npy or a folder")
    clip = load_clip(
        video, max_frames=frames, stride=stride, start=start, size=parse_size(size), pattern=pattern
    )
    d = load_depth(model, clip, kind=kind, median_depth=median_depth, device=device, batch_size=batch_size)
    save_depth(out, d)
    console.print(f"depth: {d.shape[0]} frames {d.shape[2]}x{d.shape[1]} written to {out}")


@train_app.command("dit")
def train_dit_cmd(
    config: str = typer.Option("tiny-cpu", help="Preset (tiny-cpu, paper) or a YAML/JSON config file."),
    set_: list[str] = typer.Option([], "--set", help="Override a config field: FIELD=VALUE (repeatable)."),
    resume: str | None = typer.Option(None, help="Run folder or checkpoint to continue (same next losses)."),
) -> None:
    """Train GS-DiT with accelerate (`accelerate launch -m gsdit.cli train dit ...` for many GPUs).

    The config fields are listed by `python -m gsdit.dit.train --help`.
    """
    from gsdit.dit.train import train_dit

    overrides = parse_overrides(set_)
    if resume:
        overrides["resume"] = resume
    run = train_dit(config, overrides)
    console.print(f"train dit: run written to {run}/ (loss curve: {run}/loss_curve.png)")


@train_app.command("tracker")
def train_tracker_cmd(
    config: str = typer.Option("cpu-small", help="Preset: cpu-small (this CPU, ~1 h) or paper (8 GPUs)."),
    data: Path = typer.Option(
        Path("/work/data/gsdit-synth-train"), help="Training set folder (`gsdit synth dataset`)."
    ),
    out: Path = typer.Option(Path("runs/d3dpt"), help="Run folder; an existing run is resumed."),
    variant: str = typer.Option("d3dpt", help="d3dpt (depth branch) or rgbd_raft (the ablation)."),
    set_: list[str] = typer.Option([], "--set", help="Override an option: FIELD=VALUE (JSON values)."),
) -> None:
    """Train the D3D-PT tracker with accelerate (`accelerate launch -m gsdit.tracking.train` for many GPUs).

    The options are the fields of gsdit.tracking.train.TrainConfig (steps, lr, crop, iters, ...).
    """
    from gsdit.tracking.train import resolve_config, train_tracker

    overrides = parse_overrides(set_, json_values=True)
    if variant not in ("d3dpt", "rgbd_raft"):
        raise InputError(f"--variant must be d3dpt or rgbd_raft, got {variant!r}")
    overrides.update(data=str(data), out=str(out), variant=variant)
    run = train_tracker(resolve_config(config, overrides))
    console.print(
        f"train tracker: run written to {run}/ (weights {run}/final.safetensors, loss curve loss_curve.png)"
    )


@dit_app.command("prepare")
def dit_prepare_cmd(
    pairs: Path = typer.Option(..., help="Folder of NAME/video.mp4, NAME/guidance.mp4, NAME/caption.txt."),
    out: Path = typer.Option(..., help="Cache folder to write (latents and text embeddings)."),
    model: str = typer.Option(
        ..., help="CogVideoX base or GS-DiT directory / hub id whose VAE and T5 encode."
    ),
    frames: int = typer.Option(49, help="Frames per sample (8k+1)."),
    height: int | None = typer.Option(None, help="Resize and crop to this height (default: keep)."),
    width: int | None = typer.Option(None, help="Resize and crop to this width (default: keep)."),
    guidance_source: str = typer.Option("render", help="render, inpaint-a (40% masks) or inpaint-b (grid)."),
    device: str = typer.Option("cpu", help="cpu or cuda."),
    overwrite: bool = typer.Option(False, help="Replace an existing cache."),
) -> None:
    """Encode training pairs once with the VAE and the text encoder, for `gsdit train dit`."""
    from gsdit.dit.data import prepare_dataset

    path = prepare_dataset(
        pairs,
        out,
        model,
        num_frames=frames,
        height=height,
        width=width,
        guidance_source=guidance_source,
        device=device,
        overwrite=overwrite,
    )
    console.print(f"dit prepare: cache written to {path}")


@dit_app.command("pairs")
def dit_pairs_cmd(
    out: Path = typer.Option(
        ..., help="Folder of training pairs to write (NAME/video.mp4, guidance.mp4, caption.txt)."
    ),
    synth: int = typer.Option(0, help="Number of synthetic pairs (exact tracks; training seeds only)."),
    clips: Path | None = typer.Option(
        None, help="Folder of NAME/video.mp4 + NAME/depth.npz [+ caption.txt]."
    ),
    field_from: FieldFrom = typer.Option(
        FieldFrom.tracks, help="Synthetic pairs: exact tracks or depth lifting."
    ),
    frames: int = typer.Option(49, help="Frames per pair (8k+1)."),
    size: str = typer.Option("320x512", help="HEIGHTxWIDTH."),
    backend: Backend = typer.Option(Backend.auto, help="Rasterizer backend."),
) -> None:
    """Render pseudo 4D Gaussian fields of training clips with their own cameras: GS-DiT's training pairs."""
    from gsdit.dit.pairs import build_clip_pairs, build_synth_pairs

    if synth <= 0 and clips is None:
        raise InputError("pass --synth N and/or --clips DIR")
    h, w = parse_size(size)
    with make_progress() as progress:
        if synth > 0:
            task = progress.add_task("synthetic pairs", total=synth)
            build_synth_pairs(
                out,
                synth,
                frames,
                h,
                w,
                field_from.value,
                backend=backend.value,
                on_pair=lambda i: progress.update(task, completed=i + 1),
            )
        if clips is not None:
            task = progress.add_task("clip pairs", total=None)
            build_clip_pairs(
                clips,
                out,
                frames,
                (h, w),
                backend=backend.value,
                on_pair=lambda i: progress.update(task, completed=i + 1),
            )
    console.print(f"dit pairs: written to {out}/ (next: gsdit dit prepare --pairs {out} ...)")


@trajectory_app.command("preview")
def trajectory_preview(
    spec: list[str] = typer.Argument(
        ..., help="Presets (arcball:up-left, dolly-zoom:0.5, ...) or trajectory.json"
    ),
    out: Path = typer.Option(..., "--out", help="PNG to write."),
    frames: int = typer.Option(49, help="Frames, for presets."),
    size: str = typer.Option("320x512", help="HEIGHTxWIDTH of the camera, for presets."),
    fov: float = typer.Option(60.0, help="Horizontal field of view in degrees, for presets."),
    subject: float = typer.Option(2.0, help="Subject depth in metres (dolly zoom)."),
) -> None:
    """Draw camera paths and frustums to a PNG."""
    from gsdit.camera import K_from_fov, make_trajectory, preview_trajectory

    h, w = parse_size(size)
    K = K_from_fov(w, h, fov)
    trajs = [make_trajectory(s, frames, K, w, h, subject_depth=subject) for s in spec]
    preview_trajectory(trajs, out, K=K, width=w, height=h)
    console.print(f"wrote {out}")


def main(argv: list[str] | None = None) -> None:
    """Console entry point: runs the app, turning bad input into a one-line error and exit code 2."""
    try:
        app(args=argv, prog_name="gsdit")
    except InputError as e:
        err_console.print(f"[bold red]error:[/] {e}", highlight=False, soft_wrap=True)
        sys.exit(2)
    except KeyboardInterrupt:
        err_console.print("interrupted")
        sys.exit(130)
