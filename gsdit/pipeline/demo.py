"""The built-in demo: a synthetic dynamic scene re-shot with the paper's 8 arcball cameras and a dolly
zoom."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from gsdit.camera import ARCBALL_DIRECTIONS, make_trajectory
from gsdit.field import from_depth
from gsdit.pipeline.options import OVERWRITE_HELP, Backend, opt
from gsdit.pipeline.outputs import check_output_dir
from gsdit.pipeline.reshoot import ReshootResult, reshoot
from gsdit.pipeline.sizes import check_frames, parse_size
from gsdit.pipeline.trajectories import subject_depth
from gsdit.synth import make_scene, render_scene, scene_clip

__all__ = ["DemoOptions", "run_demo"]


@dataclass(frozen=True)
class DemoOptions:
    """The demo scene and its cameras."""

    out: Path = opt(Path("outputs/demo"), "Output folder.", "--out")
    seed: int = opt(0, "Seed of the synthetic scene.")
    frames: int = opt(49, "Number of frames (the paper uses 49).")
    size: str = opt("320x512", "HEIGHTxWIDTH (the paper uses 320x512).")
    dolly: float = opt(0.4, "Dolly-zoom fraction of the subject distance.")
    backend: Backend = opt(Backend.auto, "Rasterizer backend.")
    overwrite: bool = opt(False, OVERWRITE_HELP)


def run_demo(opts: DemoOptions, progress=None) -> ReshootResult:
    """Synthesise the scene (exact depth), lift it to a field, and render the paper's cameras."""
    h, w = parse_size(opts.size)
    frames = check_frames(opts.frames)
    check_output_dir(opts.out, opts.overwrite)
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
    return reshoot(
        clip, field, trajs, opts.out, backend=opts.backend.value, progress=progress, overwrite=opts.overwrite
    )
