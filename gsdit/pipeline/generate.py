"""``generate``: render the guidance videos (:func:`gsdit.pipeline.render.render`), then repair each with
GS-DiT into ``<camera>/generated.mp4``.

The weights are loaded first and the GS-DiT options and clip rules checked before rendering, so a bad
checkpoint, device, step count or window / overlap fails before minutes of work. A clip of any length is
generated: one longer than the model's window runs in overlapping windows over the one guidance video
rendered from the one field (:mod:`gsdit.dit.long`), and ``summary.json`` gets a ``generate`` entry with
each camera's windows and seam ratios (:func:`gsdit.eval.seams.seam_report`). Without ``--size`` the clip is
resized and centre-cropped to the GS-DiT's native size (its transformer's ``sample_height`` /
``sample_width`` × the VAE factor: 64×96 for the shipped small model). With ``--keep-covered``
``generated.mp4`` is the render where the field covers the pixel and GS-DiT in the holes
(:func:`gsdit.dit.composite.keep_covered`, from ``mask.mp4``), and ``generated_raw.mp4`` GS-DiT's own video.
"""

from __future__ import annotations

import dataclasses
import logging

from gsdit.dit import checks as dit_checks
from gsdit.dit.composite import keep_covered
from gsdit.dit.generate import OFFLOAD_MODES, generate_videos, load_pipeline
from gsdit.dit.long import check_long_options, native_window, resolve_long_options
from gsdit.errors import InputError
from gsdit.eval.seams import seam_report
from gsdit.io.atomic import atomic_path
from gsdit.io.clip import Clip
from gsdit.io.contact_sheet import save_contact_sheet
from gsdit.io.video import read_video, write_video
from gsdit.pipeline.options import (
    CameraOptions,
    ClipOptions,
    DepthOptions,
    EditOptions,
    FieldFrom,
    FieldOptions,
    GenerateOptions,
    OutputOptions,
)
from gsdit.pipeline.outputs import record_outputs
from gsdit.pipeline.render import RenderJob, render
from gsdit.pipeline.source import default_depth_model

logger = logging.getLogger(__name__)

__all__ = [
    "GenerateOptions",
    "check_generate_options",
    "check_generate_clip",
    "generate",
    "load_generator",
    "repair_cameras",
]


def check_generate_options(opts: GenerateOptions) -> str:
    """The sampling and model options, before anything is loaded or rendered; returns the ``--dit`` source
    to load (:func:`gsdit.dit.checks.resolve_dit_source`: a missing path fails at once, an unreachable hub
    id fails fast or uses the local cache)."""
    if opts.offload not in OFFLOAD_MODES:
        raise InputError(f"--offload must be one of {', '.join(OFFLOAD_MODES)}, got {opts.offload!r}")
    check_long_options(opts.window, opts.overlap, opts.long_mode)
    return dit_checks.check_generate_options(opts.steps, opts.guidance_scale, opts.device, opts.dit)


def check_generate_clip(clip: Clip) -> None:
    """GS-DiT needs sizes divisible by 16 (VAE ×8, patches of 2). Any frame count is fine: the guidance is
    padded to whole windows and the padding dropped (:func:`gsdit.dit.long.plan_windows`)."""
    H, W = clip.height, clip.width
    if H % 16 or W % 16:
        raise InputError(
            f"GS-DiT needs a height and width divisible by 16; the clip is {H}x{W}: pass --size 320x512"
        )


def load_generator(gen: GenerateOptions, source: str, defaults: tuple[int, float] = (50, 6.0)):
    """(options, pipeline, window, overlap) of ``gen`` from the checked ``source``
    (:func:`check_generate_options`): the weights loaded with its device, dtype, offload and VAE options;
    steps and guidance scale left as None filled from the checkpoint's recommendation (``gsdit.json``'s
    ``sampling_steps`` / ``sampling_guidance_scale``), else from ``defaults``; the long-video windows
    resolved against the transformer's native length."""
    pipe = load_pipeline(
        source,
        device=gen.device,
        dtype=gen.dtype,
        offload=gen.offload,
        vae_tiling=gen.vae_tiling,
        vae_slicing=gen.vae_slicing,
    )
    window, overlap = resolve_long_options(
        gen.window, gen.overlap, gen.long_mode, native_window(pipe.transformer.config)
    )
    meta = pipe.gsdit_meta
    steps = next(v for v in (gen.steps, meta.sampling_steps, defaults[0]) if v is not None)
    scale = next(v for v in (gen.guidance_scale, meta.sampling_guidance_scale, defaults[1]) if v is not None)
    if (gen.steps, gen.guidance_scale) != (steps, scale):
        logger.info(
            "sampling: %d steps, CFG %g (the checkpoint's recommendation or the default)", steps, scale
        )
    return dataclasses.replace(gen, steps=int(steps), guidance_scale=float(scale)), pipe, window, overlap


def generate(
    clip_opts: ClipOptions,
    depth_opts: DepthOptions,
    field_opts: FieldOptions,
    edit_opts: EditOptions,
    cam_opts: CameraOptions,
    out: OutputOptions,
    gen: GenerateOptions,
    progress=None,  # a rich.progress.Progress, or None
) -> RenderJob:
    """Render every camera, then write ``generated.mp4`` beside each ``guidance.mp4`` and a contact sheet."""
    # 1. Options, the default depth model where needed, then the weights: a missing checkpoint (or depth
    # model, offline) fails before minutes of rendering.
    source = check_generate_options(gen)
    depth_model = default_depth_model(clip_opts, depth_opts, field_opts.field_from is FieldFrom.depth)
    gen, pipe, window, overlap = load_generator(gen, source)
    if clip_opts.size is None:  # no --size: the DiT's native size (the clip is resized and centre-cropped)
        _, H, W = dit_checks.native_shape(dict(pipe.transformer.config), pipe.vae_scale_factor_spatial)
        clip_opts = dataclasses.replace(clip_opts, size=f"{H}x{W}")
        logger.info("no --size: generating at the GS-DiT's native %dx%d", H, W)
    # 2. The guidance videos (the output folder of `gsdit render`).
    job = render(
        clip_opts,
        depth_opts,
        field_opts,
        edit_opts,
        cam_opts,
        out,
        progress=progress,
        check_clip=check_generate_clip,
        depth_model=depth_model,
    )
    repair_cameras(job.clip, job.result, pipe, source, gen, window, overlap, progress)
    return job


def repair_cameras(clip: Clip, result, pipe, source: str, gen: GenerateOptions, window: int, overlap: int,
                   progress=None) -> dict:  # fmt: skip
    """GS-DiT on every camera of a render folder (``result``: a ReshootResult): ``generated.mp4`` (and with
    ``keep_covered`` ``generated_raw.mp4``) beside each ``guidance.mp4``, ``generated_contact_sheet.png``,
    and the ``generate`` entry of ``summary.json``, which it returns."""
    # 3. GS-DiT on every camera, written next to its guidance video.
    rows = [("input", clip.frames)]
    task = progress.add_task("GS-DiT", total=len(result.cameras)) if progress is not None else None
    written, cams = [], []
    for i, cam in enumerate(result.cameras):
        guidance, _ = read_video(cam.folder / "guidance.mp4")
        (long,) = generate_videos(
            [guidance[:, : clip.height, : clip.width]],
            source,
            prompt=gen.prompt,
            num_inference_steps=gen.steps,
            guidance_scale=gen.guidance_scale,
            seed=gen.seed + i,
            negative_prompt=gen.negative_prompt,
            pipe=pipe,
            window=window,
            overlap=overlap,
            long_mode=gen.long_mode,
        )
        video = long.frames
        if gen.keep_covered:  # the raw video beside it; generated.mp4 keeps the render where covered
            write_video(cam.folder / "generated_raw.mp4", video, clip.fps)
            written.append(f"{cam.folder.name}/generated_raw.mp4")
            mask, _ = read_video(cam.folder / "mask.mp4")
            video = keep_covered(
                video, guidance[:, : clip.height, : clip.width], mask[:, : clip.height, : clip.width]
            )
        write_video(cam.folder / "generated.mp4", video, clip.fps)
        written.append(f"{cam.folder.name}/generated.mp4")
        cams.append(
            {
                "name": cam.name,
                "folder": cam.folder.name,
                "frames": len(video),
                "padded_frames": long.plan.padded_frames,
                "windows": [list(w) for w in long.plan.windows],
                "seams": seam_report(video, long.plan.windows),
            }
        )
        rows += [(f"{cam.name} (render)", guidance), (f"{cam.name} (GS-DiT)", video)]
        if task is not None:
            progress.advance(task)
    with atomic_path(result.out_dir / "generated_contact_sheet.png") as tmp:
        save_contact_sheet(tmp, rows)
    summary = {
        "dit": str(gen.dit),
        "prompt": gen.prompt,
        "steps": gen.steps,
        "guidance_scale": gen.guidance_scale,
        "seed": gen.seed,
        "window": window,
        "overlap": overlap,
        "long_mode": gen.long_mode,
        "keep_covered": gen.keep_covered,
        "cameras": cams,
    }
    record_outputs(result.out_dir, [*written, "generated_contact_sheet.png"], extra={"generate": summary})
    return summary
