"""Synthetic GS-DiT pairs along novel cameras, with their exact ground truth.

:func:`gsdit.dit.pairs.build_synth_pairs` renders the frame-0 field with the clip's own cameras: the holes
are where new content enters the view. At inference GS-DiT sees renders along *new* cameras (the arcball
protocol of :mod:`gsdit.eval.novel_view`), where the holes are the disocclusions of the new viewpoint.
Synthetic scenes can be ray-cast from any camera, so such pairs have an exact target: the scene rendered
from c2w_src(t) · offset(t) at time t.

:func:`build_synth_novel_pairs` writes pairs in the layout of :mod:`gsdit.dit.data` (``NAME/video.mp4`` =
the true novel view, ``NAME/guidance.mp4`` = the render of the frame-0 field from exact dense tracks along
the same cameras, ``NAME/caption.txt``). Scene ``i`` is :func:`gsdit.synth.dataset.sequence_scene` of
seed ``base_seed + i`` (the generator of the evaluation scenes, on training seeds only); its arcball
direction and angle are drawn from ``numpy.random.default_rng((base_seed + i, 7))``: one of the 8
directions and an angle uniform in ``degrees`` (low, high).
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from pathlib import Path

import numpy as np

from gsdit.camera import ARCBALL_DIRECTIONS, arcball
from gsdit.core.seeds import DIT_PAIRS_BASE_SEED, check_train_seeds
from gsdit.dit.pairs import check_pairs_options
from gsdit.errors import InputError
from gsdit.field import from_tracks, render_field
from gsdit.io.atomic import atomic_dir
from gsdit.io.video import write_video

__all__ = ["NOVEL_PAIRS_SEED_OFFSET", "novel_view_pair", "build_synth_novel_pairs", "hole_fraction"]

log = logging.getLogger(__name__)

NOVEL_PAIRS_SEED_OFFSET = 500_000
"""Novel-view pair ``i`` defaults to scene seed DIT_PAIRS_BASE_SEED + 500,000 + i (apart from the
own-camera pairs of ``build_synth_pairs``, which start at DIT_PAIRS_BASE_SEED)."""


def novel_view_pair(
    seed: int, frames: int, height: int, width: int, direction: str, degrees: float, backend: str = "auto"
) -> tuple[np.ndarray, np.ndarray, np.ndarray, str]:
    """(truth [T,H,W,3] uint8, guidance [T,H,W,3] uint8, alpha [T,H,W] float, caption) of one scene seed.

    The guidance is the frame-0 field (exact dense tracks) rendered along ``arcball(direction, frames,
    degrees)`` relative to the source cameras; the truth is the scene ray-cast from those cameras.
    """
    from gsdit.synth.dataset import sequence_scene
    from gsdit.synth.groundtruth import dense_tracks
    from gsdit.synth.raycast import render_scene

    scene, _ = sequence_scene(int(seed), frames, height, width)
    src = render_scene(scene)
    K = src.K[0]
    field = from_tracks(dense_tracks(scene, 0), src.rgb, K=K)
    traj = arcball(direction, frames, degrees)
    out = render_field(field, traj, backend=backend)
    truth = render_scene(scene, c2w=src.c2w @ traj.c2w, K=K, times=np.arange(frames, dtype=np.float64)).rgb
    kinds = [o.kind for o in scene.objects[2:]]
    caption = f"a room with {len(kinds)} moving objects, the camera orbiting {direction}"
    return _u8(truth), out.rgb_uint8(), np.asarray(out.alpha, np.float32), caption


def _u8(rgb: np.ndarray) -> np.ndarray:
    if rgb.dtype == np.uint8:
        return rgb
    return (np.clip(rgb, 0.0, 1.0) * 255.0).round().astype(np.uint8)


def hole_fraction(alpha: np.ndarray, threshold: float = 0.5) -> np.ndarray:  # [T]
    """Fraction of pixels per frame that the render does not cover (alpha < threshold)."""
    return (np.asarray(alpha) < threshold).mean(axis=(1, 2))


def build_synth_novel_pairs(
    out_dir: str | Path,
    num: int,
    frames: int = 49,
    height: int = 320,
    width: int = 512,
    degrees: tuple[float, float] = (15.0, 35.0),
    base_seed: int = DIT_PAIRS_BASE_SEED + NOVEL_PAIRS_SEED_OFFSET,
    backend: str = "auto",
    on_pair: Callable[[int, dict], None] | None = None,
) -> Path:
    """Write ``num`` novel-view pairs ``synth-nv-SEED`` (resumable: finished pairs are kept).

    ``on_pair(i, info)`` gets ``{"name", "direction", "degrees", "hole_fraction": [T]}`` of each new pair.
    """
    if num <= 0:
        raise InputError(f"num must be positive, got {num}")
    lo, hi = (float(d) for d in degrees)
    if not (np.isfinite(lo) and np.isfinite(hi) and 0.0 <= lo <= hi <= 90.0):
        raise InputError(f"degrees must be a range 0 <= low <= high <= 90, got {degrees}")
    check_pairs_options(frames, (height, width))
    check_train_seeds(base_seed, num)
    out_dir = Path(out_dir)
    for i in range(num):
        seed = base_seed + i
        name = f"synth-nv-{seed:08d}"
        if (out_dir / name / "caption.txt").exists():
            continue
        rng = np.random.default_rng((seed, 7))
        direction = ARCBALL_DIRECTIONS[int(rng.integers(len(ARCBALL_DIRECTIONS)))]
        deg = float(rng.uniform(lo, hi))
        truth, guide, alpha, caption = novel_view_pair(seed, frames, height, width, direction, deg, backend)
        with atomic_dir(out_dir / name) as tmp:
            write_video(tmp / "video.mp4", truth, 8.0, crf=12)
            write_video(tmp / "guidance.mp4", guide, 8.0, crf=12)
            (tmp / "caption.txt").write_text(caption + "\n")
        if on_pair:
            on_pair(i, dict(name=name, direction=direction, degrees=deg, hole_fraction=hole_fraction(alpha)))
    return out_dir
