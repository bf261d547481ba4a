"""Uni3C's ``cam_info.json``, in (format ``uni3c``).

Layout (Uni3C ``cam_render.py`` and ``alignment.py`` write it, ``src/dataset.py`` reads it)::

    {"intrinsic": 3x3, "extrinsic": [N x 4x4], "height": H, "width": W, "meta_info": {...}}

``extrinsic`` are world-to-camera matrices, OpenCV axes (``src/camera.py`` inverts them to c2w; the
world is Uni3C's own, set by ``set_initial_camera`` from the start elevation and the subject depth), so
the reader gives ``c2w = inv(w2c)`` as stored, ``mode="global"``. ``intrinsic`` is one K in pixels of
W × H with the principal point at (W/2, H/2) (taken as continuous coordinates, the centre); Uni3C's
focal-length zoom (``--focal_length``) is applied at render time and is *not* stored, so every frame
gets the same K. A per-frame [N, 3, 3] ``intrinsic`` is accepted too. As ``src/dataset.py`` does, K is
rescaled to the clip size (row 0 by W'/W, row 1 by H'/H) when ``ctx`` gives one that differs.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from gsdit.camera.formats.base import CameraFormat, ImportContext
from gsdit.camera.formats.common import (
    check_rigid,
    clip_size,
    json_suffix,
    load_json,
    matrix,
    number,
    top_level_keys,
)
from gsdit.camera.intrinsics import validate_K
from gsdit.camera.trajectory import Trajectory, validate_trajectory
from gsdit.errors import InputError

__all__ = ["FORMATS"]


def _detect(path: Path, head: str) -> bool:
    if not json_suffix(path) or '"intrinsic"' not in head:
        return False
    # a per-frame intrinsic list can push "extrinsic" beyond the first bytes: then look at the whole file
    return '"extrinsic"' in head or {"intrinsic", "extrinsic", "height", "width"} <= top_level_keys(path)


def _read(path: Path, ctx: ImportContext) -> list[Trajectory]:
    data = load_json(path)
    if not isinstance(data, dict):
        raise InputError(f"{path} must hold a JSON object with intrinsic, extrinsic, height, width")
    for key in ("intrinsic", "extrinsic", "height", "width"):
        if key not in data:
            raise InputError(f"{path}: missing '{key}'")
    size = []
    for key in ("width", "height"):
        v = number(data[key], f"{path}: {key}", positive=True)
        if v != int(v):
            raise InputError(f"{path}: {key} must be a whole number of pixels, got {v:g}")
        size.append(int(v))
    w0, h0 = size
    ext = data["extrinsic"]
    if not isinstance(ext, list) or not ext:
        raise InputError(f"{path}: 'extrinsic' must be a non-empty list of 4x4 world-to-camera matrices")
    c2w = []
    for i, m in enumerate(ext):
        w2c = check_rigid(matrix(m, (4, 4), f"{path}: extrinsic[{i}]"), f"{path}: extrinsic[{i}]")
        c2w.append(np.linalg.inv(w2c))
    N = len(c2w)
    intr = data["intrinsic"]
    per_frame = isinstance(intr, list) and len(intr) > 0 and isinstance(intr[0], list) and len(intr[0]) > 0
    if per_frame and isinstance(intr[0][0], list):
        if len(intr) != N:
            raise InputError(f"{path}: 'intrinsic' has {len(intr)} matrices for {N} extrinsics")
        K = np.stack([matrix(k, (3, 3), f"{path}: intrinsic[{i}]") for i, k in enumerate(intr)])
    else:
        K = np.repeat(matrix(intr, (3, 3), f"{path}: intrinsic")[None], N, axis=0)
    validate_K(K, where=f"{path}: intrinsic")
    W, H = clip_size(ctx, (w0, h0), str(path))
    K[:, 0, :] *= W / w0
    K[:, 1, :] *= H / h0
    traj = Trajectory(np.stack(c2w), K, None, "global", path.stem)
    validate_trajectory(traj, where=str(path))
    return [traj]


FORMATS = [
    CameraFormat(
        name="uni3c",
        description="Uni3C cam_info.json (one K, N OpenCV world-to-camera matrices, height, width)",
        suffixes=(".json",),
        detect=_detect,
        read=_read,
    )
]
