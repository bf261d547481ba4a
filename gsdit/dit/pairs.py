"""Training pairs for GS-DiT: (video, guidance, caption) by rendering pseudo 4D Gaussian fields.

GS-DiT learns to turn the render of a pseudo 4D Gaussian field into the real video. The paper builds the
field of each training clip from dense 3D tracks of its first frame and renders it with the clip's own
cameras: the guidance then shows the first frame's content carried along the tracks, with holes where
new content appears and the artefacts of splatting — what novel views show at inference.

Two sources write the layout of :mod:`gsdit.dit.data` (``NAME/video.mp4``, ``NAME/guidance.mp4``,
``NAME/caption.txt``):

- :func:`build_synth_pairs`: procedural scenes (:mod:`gsdit.synth`) with their *exact* dense tracks from
  frame 0 (``field_from="tracks"``, the paper's recipe with perfect tracks) or per-frame depth lifting
  (``"depth"``). Scene seeds come from the training range (:data:`DIT_PAIRS_BASE_SEED` + i), never from
  the held-out evaluation seeds.
- :func:`build_clip_pairs`: the user's clips ``CLIPS/NAME/video.mp4`` + ``depth.npz``/``depth.npy``
  (+ ``caption.txt``), fields from per-frame depth lifting of the given depth (``field.from_depth``); no
  tracker runs here, so these guidance videos show each frame's own content, not frame 0's carried along
  tracks.

Rendering with the clip's own cameras is the identity relative trajectory (``static``). Both check the frame
count (8k+1) and size (positive multiples of 16) that training accepts before writing anything.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from pathlib import Path

import numpy as np

from gsdit.camera import make_trajectory
from gsdit.core.seeds import DIT_PAIRS_BASE_SEED, check_train_seeds
from gsdit.depth import load_depth
from gsdit.dit.checks import check_frames, check_size
from gsdit.errors import InputError
from gsdit.field import from_depth, from_tracks, render_field
from gsdit.io.atomic import atomic_dir
from gsdit.io.video import load_clip, write_video
from gsdit.synth import make_scene, render_scene
from gsdit.synth.groundtruth import dense_tracks

__all__ = ["check_pairs_options", "build_synth_pairs", "build_clip_pairs", "render_pair_guidance"]

log = logging.getLogger(__name__)


def check_pairs_options(frames: int, size: tuple[int, int] | None) -> None:
    """What training will accept, before a pair is rendered: 8k+1 ``frames``, ``size`` (H, W) positive
    multiples of 16 (None: each clip's own size, checked when it is read)."""
    check_frames(frames, "--frames")
    if size is not None:
        check_size(size[0], size[1], "--size")


def render_pair_guidance(field, num_frames: int, backend: str = "auto") -> np.ndarray:  # [T, H, W, 3] uint8
    """The field rendered with the clip's own cameras (identity offsets)."""
    traj = make_trajectory("static", num_frames, field.K, field.image_size[1], field.image_size[0])
    return render_field(field, traj, backend=backend).rgb_uint8()


def _write_pair(out_dir: Path, name: str, video: np.ndarray, guidance: np.ndarray, caption: str, fps: float):
    with atomic_dir(out_dir / name) as tmp:
        write_video(tmp / "video.mp4", video, fps, crf=12)
        write_video(tmp / "guidance.mp4", guidance, fps, crf=12)
        (tmp / "caption.txt").write_text(caption + "\n")


def _synth_caption(scene) -> str:
    kinds = [o.kind for o in scene.objects[2:]]
    parts = [
        f"{kinds.count(k)} {k}{'es' if k == 'box' else 's'}" for k in ("sphere", "box") if kinds.count(k)
    ]
    return f"a room with a patterned floor and walls, {' and '.join(parts)} moving, filmed by a moving camera"


def build_synth_pairs(
    out_dir: str | Path,
    num: int,
    frames: int = 49,
    height: int = 320,
    width: int = 512,
    field_from: str = "tracks",
    base_seed: int = DIT_PAIRS_BASE_SEED,
    backend: str = "auto",
    on_pair: Callable[[int], None] | None = None,
) -> Path:
    """Write ``num`` synthetic pairs (resumable: finished pairs are kept)."""
    if field_from not in ("tracks", "depth"):
        raise InputError(f"field_from must be 'tracks' or 'depth', got {field_from!r}")
    if num <= 0:
        raise InputError(f"num must be positive, got {num}")
    check_pairs_options(frames, (height, width))
    check_train_seeds(base_seed, num)
    out_dir = Path(out_dir)
    for i in range(num):
        name = f"synth-{base_seed + i:08d}"
        if (out_dir / name / "caption.txt").exists():
            if on_pair:
                on_pair(i)
            continue
        scene = make_scene(seed=base_seed + i, num_frames=frames, height=height, width=width)
        r = render_scene(scene)
        if field_from == "tracks":
            field = from_tracks(dense_tracks(scene, query_frame=0), r.rgb, K=scene.K)
        else:
            field = from_depth(r.rgb, r.depth, scene.K)
        _write_pair(
            out_dir,
            name,
            r.rgb,
            render_pair_guidance(field, frames, backend),
            _synth_caption(scene),
            scene.fps,
        )
        if on_pair:
            on_pair(i)
    return out_dir


def build_clip_pairs(
    clips_dir: str | Path,
    out_dir: str | Path,
    frames: int = 49,
    size: tuple[int, int] | None = (320, 512),
    backend: str = "auto",
    on_pair: Callable[[int], None] | None = None,
) -> Path:
    """Pairs from ``CLIPS/NAME/video.mp4`` (or a frame folder ``NAME/frames``) + ``NAME/depth.npz|npy``."""
    check_pairs_options(frames, size)
    clips_dir, out_dir = Path(clips_dir), Path(out_dir)
    if not clips_dir.is_dir():
        raise InputError(f"clips folder not found: {clips_dir}")
    names = sorted(p.name for p in clips_dir.iterdir() if p.is_dir())
    if not names:
        raise InputError(f"{clips_dir}: no clip folders (NAME/video.mp4 + NAME/depth.npz)")
    for i, name in enumerate(names):
        src = clips_dir / name
        video = next((p for p in (src / "video.mp4", src / "frames") if p.exists()), None)
        depth = next((p for p in (src / "depth.npz", src / "depth.npy") if p.exists()), None)
        if video is None or depth is None:
            raise InputError(f"{src}: needs video.mp4 (or frames/) and depth.npz (or depth.npy)")
        if not (out_dir / name / "caption.txt").exists():
            clip = load_clip(video, max_frames=frames, size=size)
            if clip.num_frames != frames:
                raise InputError(f"{video}: has {clip.num_frames} frames, GS-DiT pairs need {frames}")
            if size is None:
                check_size(clip.height, clip.width, f"{video}: frame size (pass --size)")
            clip = clip.with_(depth=load_depth(depth, clip, progress=False))
            field = from_depth(clip.frames, clip.depth, clip.K)
            caption = (src / "caption.txt").read_text().strip() if (src / "caption.txt").exists() else ""
            _write_pair(
                out_dir, name, clip.frames, render_pair_guidance(field, frames, backend), caption, clip.fps
            )
        if on_pair:
            on_pair(i)
    return out_dir
