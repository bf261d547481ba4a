"""A static posed world computed in closed form (tests of multi-reference fields and posed renders).

A textured plane at z = 3 m with the front face of a box (|x|, |y| < 0.3 m at z = 1.5 m) before it, seen by
cameras that slide sideways (identity rotation, camera k at x = offsets[k]); depth and colour of every
pixel are ray-cast here, independently of the package."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

PLANE_Z, BOX_Z, BOX_HALF = 3.0, 1.5, 0.3


@dataclass
class PosedScene:
    frames: np.ndarray  # [T, H, W, 3] uint8
    depth: np.ndarray  # [T, H, W] float32 metres
    K: np.ndarray  # [3, 3]
    c2w: np.ndarray  # [T, 4, 4]


def _texture(X: np.ndarray, Y: np.ndarray, box: np.ndarray) -> np.ndarray:  # [..., 3] in [0, 1]
    r = 0.5 + 0.35 * np.sin(7.0 * X) * np.cos(5.0 * Y)
    g = 0.5 + 0.35 * np.cos(6.0 * X + 4.0 * Y)
    b = np.where(box, 0.9, 0.2 + 0.1 * np.sin(9.0 * Y))
    return np.stack([np.where(box, 0.95, r), np.where(box, 0.2, g), b], -1)


def posed_scene(offsets=(-0.25, 0.0, 0.25), height: int = 24, width: int = 32, f: float = 30.0) -> PosedScene:
    K = np.array([[f, 0, width / 2], [0, f, height / 2], [0, 0, 1.0]])
    ii, jj = np.mgrid[0:height, 0:width]
    dx, dy = (jj + 0.5 - K[0, 2]) / f, (ii + 0.5 - K[1, 2]) / f
    frames, depth, c2w = [], [], []
    for x0 in offsets:
        Xb, Yb = x0 + BOX_Z * dx, BOX_Z * dy
        box = (np.abs(Xb) < BOX_HALF) & (np.abs(Yb) < BOX_HALF)
        z = np.where(box, BOX_Z, PLANE_Z)
        X, Y = x0 + z * dx, z * dy
        frames.append((_texture(X, Y, box) * 255 + 0.5).astype(np.uint8))
        depth.append(z.astype(np.float32))
        pose = np.eye(4)
        pose[0, 3] = x0
        c2w.append(pose)
    return PosedScene(np.stack(frames), np.stack(depth), K, np.stack(c2w))
