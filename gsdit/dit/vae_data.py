"""Training and evaluation clips of the small CogVideoX VAE: procedural synthetic scenes, rendered on the fly.

Every clip is a function of one integer: sample ``j`` of a run is the scene of seed ``base_seed + j``
(:func:`gsdit.synth.dataset.sequence_scene`: 3..8 objects, 50–70° field of view) rendered along its own
camera, ``frames`` frames at ``height × width`` (ray casting takes ~0.03 s per 17×64×96 clip, so nothing is
stored), then augmented with ``numpy.random.default_rng((seed, j))``:

- a random crop of ``crop`` pixels (the VAE is fully convolutional; crops give more scenes per CPU second);
- a horizontal flip (probability ½) and time reversal (probability ½);
- with probability ``hole_prob``, black holes like those of guidance renders (where the pseudo 4D field has
  no Gaussians): 1–4 elliptic blobs whose centres drift and whose radii grow over the clip, and with
  probability ½ a black band growing in from one border (content entering the view). GS-DiT encodes such
  guidance with this VAE, so it must reproduce black regions and their edges too.

Held-out evaluation clips (:func:`eval_clip`) are the same scenes of seeds in ``EVAL_SEEDS`` (0..999) at
full size without augmentation; :func:`hole_mask` with a fixed generator makes their holed variant.
Arrays are float32 ``[3, T, H, W]`` in [-1, 1] (the VAE's input convention), clips stacked to
``[B, 3, T, H, W]``.
"""

from __future__ import annotations

import numpy as np

from gsdit.synth.dataset import sequence_scene
from gsdit.synth.raycast import render_scene

__all__ = ["render_clip", "hole_mask", "augment_clip", "training_batch", "eval_clip"]


def render_clip(seed: int, frames: int, height: int, width: int) -> np.ndarray:
    """The source video of scene ``seed``: uint8 ``[T, H, W, 3]``."""
    scene, _ = sequence_scene(int(seed), frames, height, width)
    return render_scene(scene).rgb


def hole_mask(rng: np.random.Generator, frames: int, height: int, width: int) -> np.ndarray:
    """Bool ``[T, H, W]``, True in holes: drifting, growing elliptic blobs and maybe a growing border band."""
    yy, xx = np.mgrid[0:height, 0:width].astype(np.float32)
    s = np.linspace(0.0, 1.0, frames, dtype=np.float32)[:, None, None]  # clip time in [0, 1]
    mask = np.zeros((frames, height, width), dtype=bool)
    for _ in range(int(rng.integers(1, 5))):
        c0 = rng.uniform(0, 1, 2) * (height, width)
        c1 = c0 + rng.normal(0, 0.15, 2) * (height, width)
        r0 = rng.uniform(0.0, 0.08) * min(height, width)
        r1 = r0 + rng.uniform(0.03, 0.25) * min(height, width)
        aspect = rng.uniform(0.5, 2.0)
        cy, cx = c0[0] + s * (c1[0] - c0[0]), c0[1] + s * (c1[1] - c0[1])
        r = r0 + s * (r1 - r0)
        mask |= ((yy - cy) / r) ** 2 + ((xx - cx) / (r * aspect)) ** 2 < 1.0
    if rng.uniform() < 0.5:  # a band entering from one border, 0 .. 30 % of the frame wide at the end
        side = int(rng.integers(4))
        extent = (height if side < 2 else width) * rng.uniform(0.05, 0.3) * s
        coord = (yy, height - 1 - yy, xx, width - 1 - xx)[side]
        mask |= coord < extent
    return mask


def augment_clip(
    rgb: np.ndarray,  # uint8 [T, H, W, 3]
    rng: np.random.Generator,
    crop: tuple[int, int],
    hole_prob: float,
) -> np.ndarray:  # float32 [3, T, h, w] in [-1, 1]
    """Crop, flip, time reversal and guidance-like holes (module docstring)."""
    T, H, W, _ = rgb.shape
    ch, cw = crop
    y0, x0 = int(rng.integers(0, H - ch + 1)), int(rng.integers(0, W - cw + 1))
    x = rgb[:, y0 : y0 + ch, x0 : x0 + cw].astype(np.float32) / 127.5 - 1.0
    if rng.uniform() < 0.5:
        x = x[:, :, ::-1]
    if rng.uniform() < 0.5:
        x = x[::-1]
    if rng.uniform() < hole_prob:
        x = np.where(hole_mask(rng, T, ch, cw)[..., None], np.float32(-1.0), x)
    return np.ascontiguousarray(x.transpose(3, 0, 1, 2))


def training_batch(
    seed: int,
    base_seed: int,
    first: int,  # index of the batch's first sample in the run
    batch: int,
    frames: int,
    size: tuple[int, int],  # rendered (height, width)
    crop: tuple[int, int],
    hole_prob: float,
) -> np.ndarray:  # float32 [B, 3, T, h, w]
    """Samples ``first .. first + batch − 1`` of a run: scenes ``base_seed + j``, augmented by (seed, j)."""
    clips = []
    for j in range(first, first + batch):
        rgb = render_clip(base_seed + j, frames, *size)
        clips.append(augment_clip(rgb, np.random.default_rng((int(seed), j)), crop, hole_prob))
    return np.stack(clips)


def eval_clip(seed: int, frames: int, height: int, width: int, holes: bool = False) -> np.ndarray:
    """Float32 ``[3, T, H, W]`` in [-1, 1] of scene ``seed``, with fixed black holes if ``holes``."""
    x = render_clip(seed, frames, height, width).astype(np.float32) / 127.5 - 1.0
    if holes:
        m = hole_mask(np.random.default_rng((0x401E, int(seed))), frames, height, width)
        x = np.where(m[..., None], np.float32(-1.0), x)
    return np.ascontiguousarray(x.transpose(3, 0, 1, 2))
