"""nerfstudio's two camera files, in and out: ``transforms.json`` (format ``nerfstudio``; also Stable
Virtual Camera's) and the viewer's ``camera_path.json`` (format ``camera-path``). Both hold OpenGL-axis
camera-to-world matrices (x right, y up, z back): gsdit's OpenCV c2w = c2w_gl · diag(1, −1, −1, 1).
Both are absolute poses of their own world: ``mode="global"`` as stored.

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

``camera_path.json`` (nerfstudio ``cameras/camera_paths.py`` ``get_path_from_json``, written by
``viewer/render_panel.py``): ``render_width``, ``render_height``, and ``camera_path[i]`` with
``camera_to_world`` (16 numbers, row-major 4×4) and ``fov`` (vertical, degrees): fx = fy =
(H/2)/tan(fov/2), principal point at the centre; perspective only. ``render_time`` (nerfstudio's
normalised [0, 1] scene time, present when every camera has it) becomes ``time = render_time ·
(num_frames − 1)`` when the clip length is known. ``keyframes``, ``fps``, ``seconds`` are the viewer's
and do not change the frames.

Writers: the inverse, with a ``"gsdit"`` key (``name``, ``mode``, and ``time`` of a re-timed path) that
the tools ignore and the readers use, so that read(write(traj)) gives traj back. ``transforms.json``
gets per-frame intrinsics, ``"orientation_override": "none"`` (as SEVA writes) and placeholder
``file_path`` names ``images/frame_00001.png`` …; ``camera_path.json`` needs square pixels and a
centred principal point (within :data:`SQUARE_TOL`; else one line pointing to ``transforms.json``).
"""

from __future__ import annotations

import json
import logging
import math
import re
from pathlib import Path

import numpy as np

from gsdit.camera.formats.base import CameraFormat, ExportContext, ImportContext
from gsdit.camera.formats.common import (
    GL_TO_CV,
    check_rigid,
    clip_size,
    export_K,
    is_number,
    json_suffix,
    load_json,
    matrix,
    number,
    top_level_keys,
)
from gsdit.camera.trajectory import MODES, Trajectory, validate_trajectory
from gsdit.errors import InputError
from gsdit.io.atomic import atomic_path

__all__ = ["FORMATS", "SQUARE_TOL"]

logger = logging.getLogger(__name__)

SQUARE_TOL = 1e-3
"""camera_path.json holds one vertical fov: |fx − fy| / fy and the principal point's offset from the
centre (relative to W, H) must stay below this for gsdit to write one."""
_INTRINSICS = ("fl_x", "fl_y", "cx", "cy", "w", "h")
_PINHOLE_MODELS = ("OPENCV", "PINHOLE", "SIMPLE_PINHOLE", "SIMPLE_RADIAL", "RADIAL", "FULL_OPENCV")
_DISTORTION = ("k1", "k2", "k3", "k4", "p1", "p2")


# --------------------------------------------------------------------------------------------- shared
def _object(data: object, path: Path, what: str) -> dict:
    if not isinstance(data, dict):
        raise InputError(f"{path} must hold a JSON object ({what})")
    return data


def _whole(v: object, where: str) -> int:
    x = number(v, where, positive=True)
    if x != int(x):
        raise InputError(f"{where} must be a whole number of pixels, got {x:g}")
    return int(x)


def _gsdit_meta(data: dict, path: Path, T: int) -> tuple[str, str | None, np.ndarray | None]:
    """mode, name and time from the ``"gsdit"`` key gsdit's writers add (global / None / None without)."""
    meta = data.get("gsdit", {})
    if not isinstance(meta, dict):
        raise InputError(f"{path}: 'gsdit' must be an object with mode, name, time")
    mode = meta.get("mode", "global")
    if mode not in MODES:
        raise InputError(f"{path}: gsdit.mode must be 'relative' or 'global', got {mode!r}")
    name = meta.get("name")
    if name is not None and not isinstance(name, str):
        raise InputError(f"{path}: gsdit.name must be a string, got {name!r}")
    time = None
    if "time" in meta:
        time = matrix(meta["time"], (T,), f"{path}: gsdit.time (one per frame, {T})")
    return mode, name, time


def _meta_out(traj: Trajectory) -> dict:
    meta: dict = {"name": traj.name, "mode": traj.mode}
    if traj.time is not None:
        meta["time"] = traj.time.tolist()
    return meta


def _dump(data: dict, path: Path) -> None:
    text = json.dumps(data, indent=2, allow_nan=False)
    with atomic_path(path) as tmp:
        tmp.write_text(text + "\n")


# ------------------------------------------------------------------------------------- transforms.json
def _detect_transforms(path: Path, head: str) -> bool:
    return json_suffix(path) and '"frames"' in head and '"transform_matrix"' in head


def _read_transforms(path: Path, ctx: ImportContext) -> list[Trajectory]:
    data = _object(load_json(path), path, "nerfstudio transforms.json with 'frames'")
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
            vals[key] = _whole(v, where) if key in ("w", "h") else number(v, where, positive=key[:2] == "fl")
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
    mode, name, time = _gsdit_meta(data, path, len(frames))
    traj = Trajectory(np.stack(c2w), K, time, mode, name or path.stem)
    validate_trajectory(traj, where=str(path))
    return [traj]


def _write_transforms(traj: Trajectory, path: Path, ctx: ExportContext) -> None:
    validate_trajectory(traj)
    W, H = clip_size(ImportContext(width=ctx.width, height=ctx.height), (0, 0), str(path))
    K = export_K(traj, ctx, str(path), "transforms.json")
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
    _dump({"orientation_override": "none", "frames": frames, "gsdit": _meta_out(traj)}, path)


# ------------------------------------------------------------------------------------ camera_path.json
_CAMERA_PATH_KEYS = re.compile(r'"(camera_to_world|render_height|render_width)"')


def _detect_camera_path(path: Path, head: str) -> bool:
    if not json_suffix(path):
        return False
    if '"camera_path"' in head and _CAMERA_PATH_KEYS.search(head):
        return True
    if '"keyframes"' in head and ('"default_transition_sec"' in head or '"default_fov"' in head):
        return {"camera_path", "render_height"} <= top_level_keys(path)  # keyframes first: read it all
    return False


def _read_camera_path(path: Path, ctx: ImportContext) -> list[Trajectory]:
    data = _object(load_json(path), path, "nerfstudio camera_path.json with 'camera_path'")
    for key in ("render_width", "render_height", "camera_path"):
        if key not in data:
            raise InputError(f"{path}: missing '{key}'")
    w0 = _whole(data["render_width"], f"{path}: render_width")
    h0 = _whole(data["render_height"], f"{path}: render_height")
    kind = data.get("camera_type", "perspective")
    if not isinstance(kind, str) or kind.lower() != "perspective":
        raise InputError(f"{path}: camera_type {kind!r} is not a perspective camera")
    cams = data["camera_path"]
    if not isinstance(cams, list) or not cams:
        raise InputError(f"{path}: 'camera_path' must be a non-empty list")
    c2w, f = [], []
    for i, cam in enumerate(cams):
        at = f"{path}: camera_path[{i}]"
        if not isinstance(cam, dict):
            raise InputError(f"{at} must be an object with camera_to_world and fov")
        for key in ("camera_to_world", "fov"):
            if key not in cam:
                raise InputError(f"{at}: missing '{key}'")
        M = matrix(cam["camera_to_world"], (4, 4), f"{at}.camera_to_world")
        c2w.append(check_rigid(M, f"{at}.camera_to_world") @ GL_TO_CV)
        fov = number(cam["fov"], f"{at}.fov", positive=True)
        if fov >= 180.0:
            raise InputError(f"{at}.fov must be a vertical field of view below 180 degrees, got {fov:g}")
        f.append(0.5 * h0 / math.tan(math.radians(fov) / 2.0))
    W, H = clip_size(ctx, (w0, h0), str(path))
    K = np.zeros((len(cams), 3, 3))
    K[:, 0, 0] = np.array(f) * (W / w0)
    K[:, 1, 1] = np.array(f) * (H / h0)
    K[:, 0, 2], K[:, 1, 2], K[:, 2, 2] = W / 2.0, H / 2.0, 1.0
    mode, name, time = _gsdit_meta(data, path, len(cams))
    if time is None and all(isinstance(c, dict) and "render_time" in c for c in cams):
        rt = [number(c["render_time"], f"{path}: camera_path[{i}].render_time") for i, c in enumerate(cams)]
        rt = np.array(rt)
        if ctx.num_frames is None:
            logger.warning("%s: render_time is ignored: it needs the clip's length to map to frames", path)
        else:
            time = rt * (ctx.num_frames - 1)
    traj = Trajectory(np.stack(c2w), K, time, mode, name or path.stem)
    validate_trajectory(traj, where=str(path))
    return [traj]


def _write_camera_path(traj: Trajectory, path: Path, ctx: ExportContext) -> None:
    validate_trajectory(traj)
    W, H = clip_size(ImportContext(width=ctx.width, height=ctx.height), (0, 0), str(path))
    K = export_K(traj, ctx, str(path), "camera_path.json")
    fx, fy, cx, cy = K[:, 0, 0], K[:, 1, 1], K[:, 0, 2], K[:, 1, 2]
    bad = (np.abs(fx - fy) > SQUARE_TOL * fy) | (np.abs(cx - W / 2) > SQUARE_TOL * W)
    bad |= np.abs(cy - H / 2) > SQUARE_TOL * H
    if bad.any():
        t = int(np.argmax(bad))
        raise InputError(
            f"{path}: camera_path.json holds one vertical fov with a centred principal point; frame {t} has "
            f"fx={fx[t]:g}, fy={fy[t]:g}, c=({cx[t]:g}, {cy[t]:g}) for {W}x{H}: write transforms.json instead"
        )
    if not (math.isfinite(ctx.fps) and ctx.fps > 0):
        raise InputError(f"{path}: fps must be positive, got {ctx.fps}")
    fov = np.degrees(2.0 * np.arctan(0.5 * H / fy))
    gl = [(traj.c2w[t] @ GL_TO_CV).reshape(-1).tolist() for t in range(len(traj))]
    cams = [{"camera_to_world": m, "fov": float(v), "aspect": W / H} for m, v in zip(gl, fov, strict=True)]
    keyframes = [
        {"matrix": m, "fov": float(v), "aspect": W / H, "override_transition_enabled": False}
        for m, v in zip(gl, fov, strict=True)
    ]
    data = {
        "camera_type": "perspective",
        "render_width": W,
        "render_height": H,
        "fps": float(ctx.fps),
        "seconds": len(traj) / float(ctx.fps),
        "camera_path": cams,
        "is_cycle": False,
        "smoothness_value": 0.0,
        "default_fov": float(fov[0]),
        "default_transition_sec": 1.0 / float(ctx.fps),
        "keyframes": keyframes,
        "gsdit": _meta_out(traj),
    }
    _dump(data, path)


FORMATS = [
    CameraFormat(
        name="nerfstudio",
        description="nerfstudio / Stable Virtual Camera transforms.json (OpenGL c2w, fl_x fl_y cx cy w h)",
        suffixes=(".json",),
        detect=_detect_transforms,
        read=_read_transforms,
        write=_write_transforms,
    ),
    CameraFormat(
        name="camera-path",
        description="nerfstudio viewer camera_path.json (OpenGL c2w, vertical fov, centred principal point)",
        suffixes=(".json",),
        detect=_detect_camera_path,
        read=_read_camera_path,
        write=_write_camera_path,
    ),
]
