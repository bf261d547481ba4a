"""PyTorch Dataset of the synthetic training set (``gsdit synth dataset``) with augmentations.

Each item is one sequence of :mod:`gsdit.synth.dataset` — frames, depth, intrinsics, poses and the exact
dense tracks of a random query frame — augmented for training D3D-PT under a depth-distribution shift:

1. **Crop** (random position, fixed ``crop`` size): frames, depth and the query-pixel grid of the tracks
   are cut alike; target positions shift by the crop origin, cx and cy with them; a track is visible
   only where it lands inside the crop.
2. **Horizontal flip** (probability ``flip_prob``): x → W − x for images and tracks, cx → W − cx, and the
   mirrored camera c2w → S c2w S with S = diag(−1, 1, 1, 1), so poses stay consistent with the image.
3. **Colour jitter** (:class:`ColorJitter`, one draw per sequence plus a small per-frame brightness
   flicker): brightness, contrast, saturation, hue rotation, gamma.
4. **Depth corruption** of the *input* depth only (:class:`DepthCorruption`): a global scale s
   (log-uniform), a per-frame scale jitter (temporal inconsistency), multiplicative Gaussian noise, a
   Gaussian blur that smears depth edges (as monocular depth models do), and optional dropout holes.
   Targets stay exact and metric; ``depth_scale`` = s is returned so that a trainer may instead ask for
   tracks in the corrupted depth's scale (multiply the target depth by it).

Items are dicts of torch tensors (T frames, h × w after the crop):
``frames`` [T,3,h,w] float32 in [0,1], ``depth`` [T,h,w] corrupted input depth (0 = none),
``depth_gt`` [T,h,w] exact depth, ``K`` [3,3] float32, ``c2w`` [T,4,4] float64, ``query_frame`` int64 [],
``tracks_xy`` [T,h,w,2] (continuous pixels of the crop), ``tracks_depth`` [T,h,w],
``tracks_visible`` [T,h,w] bool, ``depth_scale`` float32 [], ``seed`` int64 [], ``index`` int64 [].
Augmentations draw from ``numpy.random.default_rng((seed, epoch, index))`` so a run is reproducible;
:meth:`SynthTrackingDataset.set_epoch` changes the draws per epoch.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from scipy.ndimage import gaussian_filter

from gsdit.core.depth import valid_depth
from gsdit.errors import InputError
from gsdit.synth.dataset import list_sequences, load_sequence

__all__ = [
    "ColorJitter",
    "DepthCorruption",
    "SynthTrackingDataset",
    "color_jitter",
    "corrupt_depth",
    "crop_tracks",
]


@dataclass
class ColorJitter:
    """Photometric augmentation ranges (0 disables each)."""

    brightness: float = 0.2  # additive offset in [−b, b]
    contrast: float = 0.25  # factor in [1 − c, 1 + c] about the frame mean
    saturation: float = 0.3  # factor in [1 − s, 1 + s] about the grey value
    hue: float = 0.05  # rotation of the chroma plane by up to ±hue turns
    gamma: float = 0.2  # exponent in [1 − g, 1 + g]
    flicker: float = 0.02  # per-frame additive brightness in [−f, f]


@dataclass
class DepthCorruption:
    """Input-depth corruption ranges (each applied with its probability)."""

    scale_range: tuple[float, float] = (0.7, 1.4)  # global scale s, log-uniform
    scale_prob: float = 0.5
    frame_jitter: float = 0.03  # per-frame scale in [1 − j, 1 + j]
    noise_std: float = 0.03  # relative Gaussian noise, σ drawn in [0, noise_std]
    noise_prob: float = 0.5
    blur_sigma: tuple[float, float] = (0.5, 3.0)  # Gaussian blur in pixels
    blur_prob: float = 0.5
    dropout_prob: float = 0.0  # probability of a sequence with holes
    dropout_fraction: float = 0.05  # fraction of pixels set to 0 (no measurement)


def color_jitter(
    frames: np.ndarray,  # [T, H, W, 3] float32 in [0, 1]
    cfg: ColorJitter,
    rng: np.random.Generator,
) -> np.ndarray:  # [T, H, W, 3] float32 in [0, 1]
    """One photometric draw for the whole sequence plus a per-frame flicker."""
    x = frames
    if cfg.gamma:
        x = np.power(np.clip(x, 0.0, 1.0), rng.uniform(1 - cfg.gamma, 1 + cfg.gamma))
    if cfg.hue or cfg.saturation:
        # YIQ: rotate the chroma (I, Q) by the hue angle and scale it by the saturation factor.
        to_yiq = np.array([[0.299, 0.587, 0.114], [0.596, -0.274, -0.322], [0.211, -0.523, 0.312]])
        a = 2 * math.pi * rng.uniform(-cfg.hue, cfg.hue)
        s = rng.uniform(1 - cfg.saturation, 1 + cfg.saturation)
        rot = np.array(
            [[1, 0, 0], [0, s * math.cos(a), -s * math.sin(a)], [0, s * math.sin(a), s * math.cos(a)]]
        )
        M = (np.linalg.inv(to_yiq) @ rot @ to_yiq).astype(np.float32)
        x = x @ M.T
    if cfg.contrast:
        c = rng.uniform(1 - cfg.contrast, 1 + cfg.contrast)
        mean = x.mean(axis=(1, 2, 3), keepdims=True)
        x = (x - mean) * c + mean
    b = np.full(
        (x.shape[0], 1, 1, 1), rng.uniform(-cfg.brightness, cfg.brightness) if cfg.brightness else 0.0
    )
    if cfg.flicker:
        b += rng.uniform(-cfg.flicker, cfg.flicker, size=b.shape)
    return np.clip(x + b.astype(np.float32), 0.0, 1.0).astype(np.float32)


def corrupt_depth(
    depth: np.ndarray,  # [T, H, W] float32 metres, 0 = none
    cfg: DepthCorruption,
    rng: np.random.Generator,
) -> tuple[np.ndarray, float]:  # corrupted depth, global scale s
    """Scale, per-frame jitter, multiplicative noise, edge blur and holes (see :class:`DepthCorruption`)."""
    d = depth.astype(np.float32).copy()
    valid = valid_depth(d)
    T = d.shape[0]
    s = 1.0
    if rng.random() < cfg.scale_prob:
        lo, hi = cfg.scale_range
        s = float(math.exp(rng.uniform(math.log(lo), math.log(hi))))
    per_frame = (
        s * (1.0 + rng.uniform(-cfg.frame_jitter, cfg.frame_jitter, size=T))
        if cfg.frame_jitter
        else (np.full(T, s))
    )
    d *= per_frame.astype(np.float32)[:, None, None]
    if rng.random() < cfg.blur_prob:
        sigma = rng.uniform(*cfg.blur_sigma)
        # Normalised blur over valid pixels only, so holes do not drag depth towards 0.
        num = gaussian_filter(np.where(valid, d, 0.0), sigma=(0, sigma, sigma))
        den = gaussian_filter(valid.astype(np.float32), sigma=(0, sigma, sigma))
        d = np.where(den > 1e-3, num / np.maximum(den, 1e-3), 0.0).astype(np.float32)
    if rng.random() < cfg.noise_prob:
        sigma = rng.uniform(0.0, cfg.noise_std)
        d *= (1.0 + sigma * rng.standard_normal(d.shape)).astype(np.float32)
    if cfg.dropout_prob and rng.random() < cfg.dropout_prob:
        valid &= rng.random(d.shape) >= cfg.dropout_fraction
    d = np.where(valid & (d > 0), d, 0.0).astype(np.float32)
    return d, s


def crop_tracks(
    xy: np.ndarray,  # [T, H, W, 2] positions of every query pixel
    visible: np.ndarray,  # [T, H, W] bool
    arrays: dict[str, np.ndarray],  # other per-query-pixel arrays [T, H, W, ...] (e.g. track depth)
    y0: int,
    x0: int,
    h: int,
    w: int,
) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
    """Ground-truth tracks of the crop ``[y0, y0 + h) × [x0, x0 + w)``: query pixels inside it, positions
    shifted into its frame, and points outside the crop marked not visible."""
    xy = xy[:, y0 : y0 + h, x0 : x0 + w] - np.array([x0, y0], np.float32)
    inside = (xy[..., 0] >= 0) & (xy[..., 0] < w) & (xy[..., 1] >= 0) & (xy[..., 1] < h)
    visible = visible[:, y0 : y0 + h, x0 : x0 + w] & inside
    return xy, visible, {k: a[:, y0 : y0 + h, x0 : x0 + w] for k, a in arrays.items()}


class SynthTrackingDataset(torch.utils.data.Dataset):
    """Sequences of a ``gsdit synth dataset`` folder, augmented (module docstring).

    ``augment=False`` returns the sequences as stored (crops centred when ``crop`` is set; no flip,
    jitter or corruption) — for validation.
    """

    def __init__(
        self,
        root: str | os.PathLike,
        crop: tuple[int, int] | None = (224, 224),  # (h, w); None keeps the full frames
        augment: bool = True,
        flip_prob: float = 0.5,
        color: ColorJitter | None = None,
        depth: DepthCorruption | None = None,
        seed: int = 0,
    ) -> None:
        self.root = Path(root)
        self.files = list_sequences(self.root)
        if not self.files:
            raise InputError(f"no sequences (shard-*/seq-*.npz) in {self.root}")
        self.crop = None if crop is None else (int(crop[0]), int(crop[1]))
        self.augment = bool(augment)
        self.flip_prob = float(flip_prob)
        self.color = ColorJitter() if color is None else color
        self.depth_cfg = DepthCorruption() if depth is None else depth
        self.seed = int(seed)
        self.epoch = 0

    def set_epoch(self, epoch: int) -> None:
        self.epoch = int(epoch)

    def __len__(self) -> int:
        return len(self.files)

    def __getitem__(self, index: int) -> dict[str, torch.Tensor]:
        seq = load_sequence(self.files[index])
        rng = np.random.default_rng((self.seed, self.epoch, int(index)))
        tr = seq.tracks
        T, H, W = seq.depth.shape
        frames = seq.rgb.astype(np.float32) / 255.0
        depth, depth_gt = seq.depth, seq.depth
        xy, tz, vis = tr.xy, tr.depth, tr.visible
        K, c2w = seq.K.copy(), seq.c2w.copy()
        # 1. Crop.
        if self.crop is not None:
            h, w = self.crop
            if h > H or w > W:
                raise InputError(f"crop {h}x{w} is larger than the {H}x{W} sequences in {self.root}")
            y0 = int(rng.integers(0, H - h + 1)) if self.augment else (H - h) // 2
            x0 = int(rng.integers(0, W - w + 1)) if self.augment else (W - w) // 2
            xy, vis, rest = crop_tracks(xy, vis, {"frames": frames, "depth": depth, "tz": tz}, y0, x0, h, w)
            frames, tz = rest["frames"], rest["tz"]
            depth = depth_gt = rest["depth"]
            K[0, 2] -= x0
            K[1, 2] -= y0
            H, W = h, w
        if self.augment:
            # 2. Horizontal flip (images, query grid, targets, K and the mirrored camera).
            if rng.random() < self.flip_prob:
                frames, depth, tz, vis = (a[:, :, ::-1] for a in (frames, depth, tz, vis))
                depth_gt = depth
                xy = xy[:, :, ::-1].copy()
                xy[..., 0] = W - xy[..., 0]
                vis = vis & (xy[..., 0] < W)  # x = 0 maps to W, outside the half-open [0, W)
                K[0, 2] = W - K[0, 2]
                S = np.diag([-1.0, 1.0, 1.0, 1.0])
                c2w = S @ c2w @ S
            # 3. Colour jitter; 4. depth corruption (input only).
            frames = color_jitter(np.ascontiguousarray(frames), self.color, rng)
            depth, scale = corrupt_depth(np.ascontiguousarray(depth), self.depth_cfg, rng)
        else:
            scale = 1.0
        return {
            "frames": torch.from_numpy(np.ascontiguousarray(frames.transpose(0, 3, 1, 2))),
            "depth": torch.from_numpy(np.ascontiguousarray(depth, dtype=np.float32)),
            "depth_gt": torch.from_numpy(np.ascontiguousarray(depth_gt, dtype=np.float32)),
            "K": torch.from_numpy(K.astype(np.float32)),
            "c2w": torch.from_numpy(np.ascontiguousarray(c2w, dtype=np.float64)),
            "query_frame": torch.tensor(tr.query_frame, dtype=torch.int64),
            "tracks_xy": torch.from_numpy(np.ascontiguousarray(xy, dtype=np.float32)),
            "tracks_depth": torch.from_numpy(np.ascontiguousarray(tz, dtype=np.float32)),
            "tracks_visible": torch.from_numpy(np.ascontiguousarray(vis)),
            "depth_scale": torch.tensor(scale, dtype=torch.float32),
            "seed": torch.tensor(seq.seed, dtype=torch.int64),
            "index": torch.tensor(int(index), dtype=torch.int64),
        }
