"""Export a whole field for other tools: one 3DGS ``.ply`` per frame plus an ``index.json``.

A 4D viewer (or a script) plays ``frame_00000.ply``, ``frame_00001.ply``, ... as the frames of the clip;
each holds the Gaussians alive at that frame with the vertex properties of :mod:`gsdit.field.ply` (the
attribute names of the 3DGS code). Coordinates are the source camera's at that frame (OpenCV axes: x
right, y down, z forward), as :func:`~gsdit.field.ply.export_ply` writes them, or, given the clip's
camera-to-world poses ``c2w`` [T, 4, 4], world coordinates (each Gaussian's rotation is then the camera's,
so anisotropic scales keep their orientation). ``index.json``::

    {"format": "gsdit-ply-sequence", "version": 1, "coordinates": "camera" | "world",
     "axes": "opencv", "frames": [{"t": 0, "file": "frame_00000.ply", "count": 163840}, ...],
     "fps": 24.0 (when given), "K": 3x3, "image_size": [H, W], "source": "depth" | "tracks",
     "properties": ["x", "y", "z", ...]}

Every file is written atomically, ``index.json`` last (a folder with an index is complete).
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from gsdit.errors import InputError
from gsdit.field.field import PseudoGaussianField
from gsdit.field.ply import PLY_PROPERTIES, write_ply
from gsdit.io.atomic import atomic_path

__all__ = ["export_ply_sequence", "INDEX", "frame_file"]

INDEX = "index.json"


def frame_file(t: int) -> str:
    """The file name of frame ``t`` in a sequence folder."""
    return f"frame_{t:05d}.ply"


def _quaternion(R: np.ndarray) -> np.ndarray:  # [4] (w, x, y, z)
    """The unit quaternion of a rotation matrix (Shepperd's method: the largest diagonal term first)."""
    tr = np.trace(R)
    if tr > 0:
        s = 2 * np.sqrt(1 + tr)
        q = [0.25 * s, (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s]
    else:
        i = int(np.argmax(np.diag(R)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2 * np.sqrt(1 + R[i, i] - R[j, j] - R[k, k])
        q = np.zeros(4)
        q[0] = (R[k, j] - R[j, k]) / s
        q[1 + i] = 0.25 * s
        q[1 + j] = (R[j, i] + R[i, j]) / s
        q[1 + k] = (R[k, i] + R[i, k]) / s
    q = np.asarray(q, np.float64)
    return q / np.linalg.norm(q)


def _check(field: PseudoGaussianField, frames, c2w, fps) -> tuple[list[int], np.ndarray | None]:
    T = field.num_frames
    ts = list(range(T)) if frames is None else [int(t) for t in frames]
    bad = [t for t in ts if not 0 <= t < T]
    if bad:
        raise InputError(f"frames {bad} outside the field's 0..{T - 1}")
    if len(set(ts)) != len(ts):
        raise InputError("frames must not repeat")
    if c2w is not None:
        c2w = np.asarray(c2w, np.float64)
        if c2w.shape != (T, 4, 4) or not np.all(np.isfinite(c2w)):
            raise InputError(f"c2w must be finite camera-to-world poses [{T},4,4], got {c2w.shape}")
        R = c2w[ts, :3, :3]
        if not np.allclose(R @ R.transpose(0, 2, 1), np.eye(3), atol=1e-4):
            raise InputError("c2w rotations must be orthonormal (rigid camera poses)")
    if fps is not None and not (np.isfinite(fps) and fps > 0):
        raise InputError(f"fps must be a finite number > 0, got {fps}")
    return ts, c2w


def export_ply_sequence(
    field: PseudoGaussianField,
    out_dir: str | os.PathLike,
    frames: list[int] | None = None,
    c2w: np.ndarray | None = None,  # [T, 4, 4] camera-to-world; None: camera-t coordinates
    fps: float | None = None,
) -> list[Path]:
    """Write ``frame_TTTTT.ply`` for every frame of ``frames`` (default: all) and ``index.json`` into
    ``out_dir``; returns the .ply paths in the order of ``frames`` (module docstring)."""
    ts, c2w = _check(field, frames, c2w, fps)
    out_dir = Path(out_dir)
    paths, entries = [], []
    for t in ts:
        g = field.frame(t)
        means, rotation = g.means, None
        if c2w is not None:
            M = c2w[t]
            means = (g.means.astype(np.float64) @ M[:3, :3].T + M[:3, 3]).astype(np.float32)
            rotation = _quaternion(M[:3, :3])
        path = out_dir / frame_file(t)
        count = write_ply(path, means, g.colors, g.opacities, g.scales, rotation)
        paths.append(path)
        entries.append({"t": t, "file": path.name, "count": count})
    index = {
        "format": "gsdit-ply-sequence",
        "version": 1,
        "coordinates": "camera" if c2w is None else "world",
        "axes": "opencv",
        "frames": entries,
        **({} if fps is None else {"fps": float(fps)}),
        "K": np.asarray(field.K, np.float64).tolist(),
        "image_size": list(field.image_size),
        "source": field.source,
        "properties": list(PLY_PROPERTIES),
    }
    with atomic_path(out_dir / INDEX) as tmp:
        tmp.write_text(json.dumps(index, indent=1) + "\n")
    return paths
