"""nerfstudio's ``transforms.json``, in and out (format ``nerfstudio``; also Stable Virtual Camera's).

OpenGL-axis camera-to-world matrices (x right, y up, z back): gsdit's OpenCV c2w = c2w_gl ·
diag(1, −1, −1, 1). Absolute poses of the file's own world: ``mode="global"`` as stored.

``transforms.json`` (nerfstudio ``nerfstudio_dataparser.py``; SEVA ``seva/data_io.py`` ``ReconfusionParser``):
``frames[i].transform_matrix`` (4×4, or 3×4) and ``fl_x fl_y cx cy w h`` in pixels (continuous
coordinates: nerfstudio casts rays through pixel centres at +0.5), each either at the top level — which
wins, in both tools — or in every frame. ``applied_transform`` (3×4) and ``applied_scale`` record what
data processing did to the original world (saved = A · original, translations then × scale);
the reader undoes them as nerfstudio's ``transform_poses_to_original_space`` does (t / scale, then
inv(A) ·), so a COLMAP-posed clip and its ``ns-process-data`` output agree. ``orientation_override``
steers only nerfstudio's training-time auto-orientation and is ignored (poses are read as stored).
Frames keep the file's order (nerfstudio sorts by file name, SEVA keeps the order). Distortion is
ignored (one warning); fisheye and equirectangular camera models are refused. K is scaled to the clip
size (``ctx``), else to the first frame's ``w × h``.

Writer: the inverse, with per-frame intrinsics, ``"orientation_override": "none"`` (as SEVA writes),
placeholder ``file_path`` names ``images/frame_00001.png`` … and a ``"gsdit"`` key (``name``, ``mode``,
and ``time`` of a re-timed path) that the tools ignore and the reader uses, so that read(write(traj))
gives traj back. The viewer's ``camera_path.json`` is :mod:`gsdit.camera.formats.nerfstudio_viewer`.
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np

from gsdit.camera.formats.base import CameraFormat, ExportContext, ImportContext
from gsdit.camera.formats.common import (
    GL_TO_CV,
    check_rigid,
    clip_size,
    export_setup,
    gsdit_meta,
    gsdit_meta_out,
    is_number,
    json_object,
    json_suffix,
    load_json,
    matrix,
    number,
    whole_pixels,
    write_json,
)
from gsdit.camera.trajectory import Trajectory, validate_trajectory
from gsdit.errors import InputError

__all__ = ["FORMATS"]

logger = logging.getLogger(__name__)

_INTRINSICS = ("fl_x", "fl_y", "cx", "cy", "w", "h")
_PINHOLE_MODELS = ("OPENCV", "PINHOLE", "SIMPLE_PINHOLE", "SIMPLE_RADIAL", "RADIAL", "FULL_OPENCV")
_DISTORTION = ("k1", "k2", "k3", "k4", "p1", "p2")


def _detect_transforms(path: Path, head: str) -> bool:
    return json_suffix(path) and '"frames"' in head and '"transform_matrix"' in head


def _read_transforms(path: Path, ctx: ImportContext) -> list[Trajectory]:
    data = json_object(load_json(path), path, "nerfstudio transforms.json with 'frames'")
    frames = data.get("frames")
    if not isinstance(frames, list) or not frames:
        raise InputError(f"{path}: 'frames' must be a non-empty list")
    model = data.get("camera_model", "OPENCV")
    if model not in _PINHOLE_MODELS:
        models = ", ".join(_PINHOLE_MODELS)
        raise InputError(f"{path}: camera_model {model!r} is not a pinhole; gsdit reads {models}")
    A = np.eye(4)
    if "applied_transform" in data:
        A[:3] = matrix(data["applied_transform"], (3, 4), f"{path}: applied_transform")
        check_rigid(A, f"{path}: applied_transform")
    scale = number(data.get("applied_scale", 1.0), f"{path}: applied_scale", positive=True)
    A_inv = np.linalg.inv(A)

    c2w, K, sizes, distorted = [], [], [], False
    for i, fr in enumerate(frames):
        at = f"{path}: frames[{i}]"
        if not isinstance(fr, dict):
            raise InputError(f"{at} must be an object with 'transform_matrix'")
        if "transform_matrix" not in fr:
            raise InputError(f"{at}: missing 'transform_matrix'")
        M = fr["transform_matrix"]
        if isinstance(M, list) and len(M) == 3:  # nerfstudio keeps only the top 3 rows
            T = np.eye(4)
            T[:3] = matrix(M, (3, 4), f"{at}.transform_matrix")
        else:
            T = matrix(M, (4, 4), f"{at}.transform_matrix")
        check_rigid(T, f"{at}.transform_matrix")
        T[:3, 3] /= scale
        c2w.append(A_inv @ T @ GL_TO_CV)
        vals = {}
        for key in _INTRINSICS:
            if key in data:
                v, where = data[key], f"{path}: {key}"
            elif key in fr:
                v, where = fr[key], f"{at}.{key}"
            else:
                raise InputError(f"{at}: missing '{key}' (give it in every frame or at the top level)")
            vals[key] = (
                whole_pixels(v, where) if key in ("w", "h") else number(v, where, positive=key[:2] == "fl")
            )
        K.append([[vals["fl_x"], 0.0, vals["cx"]], [0.0, vals["fl_y"], vals["cy"]], [0.0, 0.0, 1.0]])
        sizes.append((vals["w"], vals["h"]))
        distorted |= any(is_number(src.get(k)) and src.get(k) != 0 for src in (data, fr) for k in _DISTORTION)
    if distorted:
        logger.warning("%s: lens distortion coefficients are ignored (gsdit cameras are pinholes)", path)
    W, H = clip_size(ctx, sizes[0], str(path))
    K = np.array(K)
    s = np.array([[W / w, H / h] for w, h in sizes])
    K[:, 0, :] *= s[:, :1]
    K[:, 1, :] *= s[:, 1:]
    mode, name, time = gsdit_meta(data, path, len(frames))
    traj = Trajectory(np.stack(c2w), K, time, mode, name or path.stem)
    validate_trajectory(traj, where=str(path))
    return [traj]


def _write_transforms(traj: Trajectory, path: Path, ctx: ExportContext) -> None:
    W, H, K = export_setup(traj, ctx, path, "transforms.json")
    frames = []
    for t in range(len(traj)):
        frames.append(
            {
                "file_path": f"images/frame_{t + 1:05d}.png",
                "transform_matrix": (traj.c2w[t] @ GL_TO_CV).tolist(),
                "fl_x": float(K[t, 0, 0]),
                "fl_y": float(K[t, 1, 1]),
                "cx": float(K[t, 0, 2]),
                "cy": float(K[t, 1, 2]),
                "w": W,
                "h": H,
            }
        )
    write_json({"orientation_override": "none", "frames": frames, "gsdit": gsdit_meta_out(traj)}, path)


FORMATS = [
    CameraFormat(
        name="nerfstudio",
        description="nerfstudio / Stable Virtual Camera transforms.json (OpenGL c2w, fl_x fl_y cx cy w h)",
        suffixes=(".json",),
        detect=_detect_transforms,
        read=_read_transforms,
        write=_write_transforms,
    ),
]
