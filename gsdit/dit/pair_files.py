"""The files of one training pair (layout in :mod:`gsdit.dit.pairs`): the guidance render, its coverage, and
a pair folder written whole and byte-for-byte reproducibly (videos through x264's C code,
``write_video(deterministic=True)``).

``coverage.npz`` holds ``alpha`` [T, H, W] uint8 = ⌊255·α + ½⌋ of the render's coverage α, so that
``alpha < 128`` is exactly ``α < 0.5``, the hole test of :func:`hole_fractions`. It is written with fixed
zip timestamps (``numpy.savez`` stamps the current time), so equal inputs give equal bytes.
"""

from __future__ import annotations

import io
import json
import zipfile
from pathlib import Path

import numpy as np

from gsdit.camera import make_trajectory
from gsdit.errors import InputError
from gsdit.field import PseudoGaussianField, RenderedVideo, render_field
from gsdit.io.atomic import atomic_dir, atomic_path
from gsdit.io.video import write_video

__all__ = [
    "HOLE_ALPHA",
    "PAIR_FILES",
    "render_pair_guidance",
    "hole_fractions",
    "coverage_uint8",
    "save_coverage",
    "read_coverage",
    "write_pair",
]

HOLE_ALPHA = 0.5
"""A guidance pixel is a hole where the render's coverage α is below this (the renderer's own threshold)."""

PAIR_FILES = ("video.mp4", "guidance.mp4", "coverage.npz", "caption.txt", "pair.json")
"""What every pair folder holds."""

_ZIP_TIME = (1980, 1, 1, 0, 0, 0)  # the earliest zip timestamp: the same bytes on every run


def render_pair_guidance(
    field: PseudoGaussianField, num_frames: int, backend: str = "auto", sizing: str = "adaptive"
) -> RenderedVideo:
    """The field rendered with the clip's own cameras (identity offsets, the ``static`` trajectory) on a
    black background: rgb [T, H, W, 3] in [0, 1] (holes black), alpha [T, H, W]."""
    traj = make_trajectory("static", num_frames, field.K, field.image_size[1], field.image_size[0])
    return render_field(field, traj, backend=backend, sizing=sizing)


def hole_fractions(alpha: np.ndarray) -> np.ndarray:  # [T, H, W] float α or uint8 coverage -> [T] float64
    """The share of each frame's pixels that are holes (α < :data:`HOLE_ALPHA`)."""
    a = np.asarray(alpha)
    holes = a < 128 if a.dtype == np.uint8 else a < HOLE_ALPHA
    return holes.reshape(len(a), -1).mean(axis=1, dtype=np.float64)


def coverage_uint8(alpha: np.ndarray) -> np.ndarray:  # [T, H, W] float -> uint8
    """⌊255·α + ½⌋ of α clipped to [0, 1]: ``< 128`` exactly where α < 0.5."""
    a = np.clip(np.asarray(alpha, np.float64), 0.0, 1.0)
    return np.floor(a * 255.0 + 0.5).astype(np.uint8)


def save_coverage(path: str | Path, alpha_u8: np.ndarray) -> Path:
    """Write ``coverage.npz`` (key ``alpha``, deflated, fixed timestamps) atomically."""
    a = np.ascontiguousarray(alpha_u8)
    if a.dtype != np.uint8 or a.ndim != 3:
        raise InputError(f"coverage must be uint8 [T,H,W], got {a.dtype} {a.shape}")
    buf = io.BytesIO()
    np.lib.format.write_array(buf, a, allow_pickle=False)
    path = Path(path)
    with atomic_path(path) as tmp:
        with zipfile.ZipFile(tmp, "w", compression=zipfile.ZIP_DEFLATED) as z:
            info = zipfile.ZipInfo("alpha.npy", date_time=_ZIP_TIME)
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = 0o600 << 16
            z.writestr(info, buf.getvalue())
    return path


def read_coverage(pair_dir: str | Path) -> np.ndarray:  # [T, H, W] float32 α in [0, 1]
    """The render's coverage of a pair, α = alpha / 255 (holes: α < 0.5)."""
    path = Path(pair_dir) / "coverage.npz"
    try:
        with np.load(path, allow_pickle=False) as z:
            a = z["alpha"]
    except (OSError, KeyError, ValueError, zipfile.BadZipFile) as e:
        raise InputError(
            f"cannot read {path}: {str(e).splitlines()[0] if str(e) else type(e).__name__}"
        ) from None
    return a.astype(np.float32) / np.float32(255.0)


def write_pair(
    out_dir: Path,
    name: str,
    video: np.ndarray,  # [T, H, W, 3] uint8 the target clip
    guidance: RenderedVideo,
    caption: str,
    fps: float,
    record: dict,
    crf: int = 12,
) -> Path:
    """``out_dir/name`` with :data:`PAIR_FILES`, put in place whole (:func:`gsdit.io.atomic.atomic_dir`); the
    videos H.264 at ``crf`` (0: lossless), deterministic."""
    with atomic_dir(Path(out_dir) / name) as tmp:
        write_video(tmp / "video.mp4", video, fps, crf=crf, deterministic=True)
        write_video(tmp / "guidance.mp4", guidance.rgb_uint8(), fps, crf=crf, deterministic=True)
        save_coverage(tmp / "coverage.npz", coverage_uint8(guidance.alpha))
        (tmp / "caption.txt").write_text(caption + "\n")
        (tmp / "pair.json").write_text(json.dumps(record, indent=1) + "\n")
    return Path(out_dir) / name
