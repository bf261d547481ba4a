"""Posed RGB-D folders in the 7-Scenes layout (as redistributed by tsdf-fusion-python).

    frame-000000.color.jpg   RGB
    frame-000000.depth.png   16-bit depth in millimetres, 0 = no measurement
    frame-000000.pose.txt    4×4 camera-to-world (OpenCV axes), metres
    camera-intrinsics.txt    3×3 K shared by colour and depth

7-Scenes' K has its principal point at (320, 240) for 640×480 images, i.e. already the centre in the
continuous convention of DESIGN.md, so it is used as is.
"""

from __future__ import annotations

import os
from pathlib import Path

import cv2
import numpy as np

from gsdit.errors import InputError
from gsdit.io.clip import Clip
from gsdit.io.intrinsics import load_K

__all__ = ["is_rgbd_folder", "load_rgbd_folder", "load_poses", "orthonormalize_poses"]

DEPTH_SCALE_MM = 0.001


def is_rgbd_folder(path: str | os.PathLike) -> bool:
    p = Path(path)
    return p.is_dir() and any(p.glob("*.color.*")) and any(p.glob("*.depth.png"))


def load_poses(path: str | os.PathLike, frame_ids: list[str] | None = None) -> np.ndarray:  # [T, 4, 4]
    """Camera-to-world poses from a .npy/.npz [T,4,4], a .txt with T·4 rows, or a folder of *.pose.txt."""
    p = Path(path)
    if not p.exists():
        raise InputError(f"poses not found: {p}")
    try:
        if p.is_dir():
            files = sorted(p.glob("*.pose.txt"))
            if frame_ids is not None:
                files = [p / f"{fid}.pose.txt" for fid in frame_ids]
            if not files:
                raise InputError(f"{p}: no *.pose.txt files")
            poses = np.stack([np.loadtxt(f).reshape(4, 4) for f in files])
        elif p.suffix == ".npy":
            poses = np.load(p, allow_pickle=False)
        elif p.suffix == ".npz":
            with np.load(p, allow_pickle=False) as z:
                poses = z["c2w"] if "c2w" in z.files else z[z.files[0]]
        else:
            poses = np.loadtxt(p).reshape(-1, 4, 4)
    except (OSError, ValueError) as e:
        if isinstance(e, InputError):
            raise
        raise InputError(f"cannot read poses {p}: {e}") from None
    poses = np.asarray(poses, dtype=np.float64)
    if poses.ndim != 3 or poses.shape[1:] != (4, 4) or not np.all(np.isfinite(poses)):
        raise InputError(f"poses {p} must be finite [T,4,4], got {poses.shape}")
    return orthonormalize_poses(poses, str(p))


def orthonormalize_poses(poses: np.ndarray, where: str, tol: float = 1e-2) -> np.ndarray:  # [T, 4, 4]
    """Project recorded rotations onto the nearest rotation (SVD).

    Recorded poses carry rounding and tracking noise (7-Scenes' rotations deviate from orthonormal by
    about 1e-4); poses further than ``tol`` from a rigid motion are an error, not noise.
    """
    R = poses[:, :3, :3]
    err = np.abs(np.swapaxes(R, 1, 2) @ R - np.eye(3)).max(axis=(1, 2))
    bad = np.flatnonzero((err > tol) | (np.linalg.det(R) <= 0) | np.any(poses[:, 3] != [0, 0, 0, 1], axis=1))
    if bad.size:
        raise InputError(f"poses {where}: pose {bad[0]} is not a rigid camera-to-world transform")
    U, _, Vt = np.linalg.svd(R)
    out = poses.copy()
    out[:, :3, :3] = U @ Vt
    return out


def load_rgbd_folder(
    path: str | os.PathLike, max_frames: int | None = None, stride: int = 1, start: int = 0, fps: float = 30.0
) -> Clip:
    """Read a 7-Scenes-style folder into a posed :class:`Clip` with sensor depth in metres."""
    p = Path(path)
    colors = sorted(p.glob("*.color.jpg")) + sorted(p.glob("*.color.png"))
    if not colors:
        raise InputError(f"{p}: no *.color.jpg/png frames")
    colors = colors[start::stride]
    if max_frames is not None:
        colors = colors[:max_frames]
    ids = [c.name.split(".color.")[0] for c in colors]
    frames, depth = [], []
    for fid, c in zip(ids, colors, strict=True):
        img = cv2.imread(str(c), cv2.IMREAD_COLOR)
        d = cv2.imread(str(p / f"{fid}.depth.png"), cv2.IMREAD_UNCHANGED)
        if img is None:
            raise InputError(f"cannot read {c}")
        if d is None or d.dtype != np.uint16:
            raise InputError(f"{p / (fid + '.depth.png')}: missing or not a 16-bit PNG")
        if d.shape != img.shape[:2]:
            raise InputError(f"{fid}: depth is {d.shape}, colour is {img.shape[:2]}")
        frames.append(cv2.cvtColor(img, cv2.COLOR_BGR2RGB))
        depth.append(d.astype(np.float32) * DEPTH_SCALE_MM)
    K_file = p / "camera-intrinsics.txt"
    if not K_file.exists():
        raise InputError(f"{p}: camera-intrinsics.txt not found")
    K = load_K(K_file, width=frames[0].shape[1], height=frames[0].shape[0])
    c2w = load_poses(p, ids) if (p / f"{ids[0]}.pose.txt").exists() else None
    return Clip(
        frames=np.stack(frames),
        fps=fps / stride,
        K=K,
        c2w=c2w,
        depth=np.stack(depth),
        name=p.name,
        meta={"frame_ids": ids},
    )
