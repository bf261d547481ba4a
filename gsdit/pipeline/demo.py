"""The built-in demo: a synthetic dynamic scene re-shot with the paper's 8 arcball cameras and a dolly
zoom; with ``--generate`` every camera is then repaired by GS-DiT (by default the small GS-DiT shipped in
``weights/gsdit-dit-cpu-small``, at its native size and window: 64×96, 17 frames) into ``generated.mp4``.

The GS-DiT weights are loaded, and the size checked against them, before the scene is synthesised.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

from gsdit.camera import ARCBALL_DIRECTIONS, make_trajectory
from gsdit.errors import InputError
from gsdit.field import from_depth
from gsdit.pipeline.options import OVERWRITE_HELP, Backend, GenerateOptions, opt
from gsdit.pipeline.outputs import check_output_dir
from gsdit.pipeline.reshoot import ReshootResult, reshoot
from gsdit.pipeline.sizes import check_frames, parse_size
from gsdit.pipeline.trajectories import subject_depth
from gsdit.synth import make_scene, render_scene, scene_clip
from gsdit.utils.weights import DEFAULT_DIT_NAME, shipped_dit

__all__ = ["DemoOptions", "run_demo"]


@dataclass(frozen=True)
class DemoOptions:
    """The demo scene and its cameras."""

    out: Path = opt(Path("outputs/demo"), "Output folder.", "--out")
    seed: int = opt(0, "Seed of the synthetic scene.")
    frames: int | None = opt(
        None, "Number of frames (default 49, as in the paper; with --generate the GS-DiT's window: 17)."
    )
    size: str | None = opt(
        None, "HEIGHTxWIDTH (default 320x512, as in the paper; with --generate the GS-DiT's size: 64x96)."
    )
    dolly: float = opt(0.4, "Dolly-zoom fraction of the subject distance.")
    backend: Backend = opt(Backend.auto, "Rasterizer backend.")
    overwrite: bool = opt(False, OVERWRITE_HELP)
    generate: bool = opt(False, "Repair every camera with GS-DiT into generated.mp4 (see --dit).")
    dit: str | None = opt(
        None, f"GS-DiT for --generate: checkpoint folder or hub id (default: weights/{DEFAULT_DIT_NAME})."
    )
    steps: int | None = opt(
        None, "Denoising steps of --generate (default: the checkpoint's recommendation, else 25)."
    )
    guidance_scale: float | None = opt(
        None, "CFG weight of --generate (default: the checkpoint's recommendation, else 1: no CFG)."
    )
    keep_covered: bool = opt(False, "With --generate: keep the render where covered, GS-DiT in the holes.")


_PAPER_SIZE, _PAPER_FRAMES = (320, 512), 49


def _load_dit(opts: DemoOptions):
    """(GenerateOptions, source, pipeline, window, overlap, native (T, H, W)) of ``--generate``, checked and
    loaded as ``gsdit generate`` does."""
    from gsdit.dit.checks import native_shape
    from gsdit.pipeline.generate import check_generate_options, load_generator

    dit = opts.dit if opts.dit is not None else str(shipped_dit())
    gen = GenerateOptions(
        dit=dit,
        prompt="",  # replaced by the scene's caption (the training pairs' kind) once the scene exists
        steps=opts.steps,
        guidance_scale=opts.guidance_scale,
        seed=opts.seed,
        keep_covered=opts.keep_covered,
    )
    source = check_generate_options(gen)
    gen, pipe, window, overlap = load_generator(gen, source, defaults=(25, 1.0))
    native = native_shape(dict(pipe.transformer.config), pipe.vae_scale_factor_spatial)
    return gen, source, pipe, window, overlap, native


def run_demo(opts: DemoOptions, progress=None) -> ReshootResult:
    """Synthesise the scene (exact depth), lift it to a field, and render the paper's cameras."""
    size, frames = parse_size(opts.size), check_frames(opts.frames)
    check_output_dir(opts.out, opts.overwrite)
    dit = _load_dit(opts) if opts.generate else None
    if dit is not None:  # the DiT's native shape unless given; GS-DiT's size rule before any work
        native = dit[5]
        size, frames = size or native[1:], frames or native[0]
        if size[0] % 16 or size[1] % 16:
            raise InputError(f"--generate needs --size divisible by 16, got {size[0]}x{size[1]}")
    h, w = size or _PAPER_SIZE
    frames = frames or _PAPER_FRAMES
    # 1. The scene, ray cast exactly: frames, metric depth, K, poses, object masks.
    task = progress.add_task("synthesise scene", total=1) if progress is not None else None
    scene = make_scene(seed=opts.seed, num_frames=frames, height=h, width=w)
    clip = scene_clip(scene, render_scene(scene))
    if task is not None:
        progress.advance(task)
    # 2. The pseudo 4D Gaussian field from per-frame depth lifting.
    field = from_depth(clip.frames, clip.depth, clip.K)
    # 3. The paper's evaluation cameras: arcball in 8 directions (30°), and a dolly zoom.
    d0 = subject_depth(clip.depth[0])
    specs = [f"arcball:{d}" for d in ARCBALL_DIRECTIONS] + [f"dolly-zoom:{opts.dolly}"]
    trajs = [make_trajectory(s, frames, clip.K, w, h, subject_depth=d0) for s in specs]
    # 4. Render every camera and write the output folder.
    result = reshoot(
        clip, field, trajs, opts.out, backend=opts.backend.value, progress=progress, overwrite=opts.overwrite
    )
    # 5. --generate: GS-DiT on every camera, in windows of its native length.
    if dit is not None:
        from gsdit.dit.pairs import _synth_caption as synth_caption
        from gsdit.pipeline.generate import repair_cameras

        gen, source, pipe, window, overlap, _ = dit
        gen = dataclasses.replace(gen, prompt=synth_caption(scene))
        repair_cameras(clip, result, pipe, source, gen, window, overlap, progress)
    return result
