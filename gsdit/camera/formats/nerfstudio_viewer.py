"""nerfstudio's viewer ``camera_path.json``, in and out (format ``camera-path``).

OpenGL-axis camera-to-world matrices (x right, y up, z back): gsdit's OpenCV c2w = c2w_gl ·
diag(1, −1, −1, 1); the viewer writes them in the world of the trained model (nerfstudio's dataparser
output): ``mode="global"`` as stored.

``camera_path.json`` (nerfstudio ``cameras/camera_paths.py`` ``get_path_from_json``, written by
``viewer/render_panel.py``): ``render_width``, ``render_height``, and ``camera_path[i]`` with
``camera_to_world`` (16 numbers, row-major 4×4) and ``fov`` (vertical, degrees): fx = fy =
(H/2)/tan(fov/2), principal point at the centre; perspective only. ``render_time`` (nerfstudio's
normalised [0, 1] scene time, present when every camera has it) becomes ``time = render_time ·
(num_frames − 1)`` when the clip length is known. ``keyframes``, ``fps``, ``seconds`` are the viewer's
and do not change the frames.

Writer: the inverse, ``camera_type`` perspective, ``fps`` and ``seconds`` (= frames / fps, what
``ns-render`` reads), the frames also as viewer ``keyframes`` (so that the viewer's Load Path opens it),
and a ``"gsdit"`` key (``name``, ``mode``, ``time``) that nerfstudio ignores and the reader uses. One
vertical fov per frame cannot hold fx ≠ fy or an off-centre principal point: beyond :data:`SQUARE_TOL`
the writer refuses in one line and points to ``transforms.json``, which keeps them.
"""

from __future__ import annotations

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
    export_setup,
    gsdit_meta,
    gsdit_meta_out,
    json_object,
    json_suffix,
    load_json,
    matrix,
    number,
    top_level_keys,
    whole_pixels,
    write_json,
)
from gsdit.camera.trajectory import Trajectory, validate_trajectory
from gsdit.errors import InputError

__all__ = ["FORMATS", "SQUARE_TOL"]

logger = logging.getLogger(__name__)

SQUARE_TOL = 1e-3
"""camera_path.json holds one vertical fov: |fx − fy| / fy and the principal point's offset from the
centre (relative to W, H) must stay below this for gsdit to write one."""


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
    data = json_object(load_json(path), path, "nerfstudio camera_path.json with 'camera_path'")
    for key in ("render_width", "render_height", "camera_path"):
        if key not in data:
            raise InputError(f"{path}: missing '{key}'")
    w0 = whole_pixels(data["render_width"], f"{path}: render_width")
    h0 = whole_pixels(data["render_height"], f"{path}: render_height")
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
    mode, name, time = gsdit_meta(data, path, len(cams))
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
    W, H, K = export_setup(traj, ctx, path, "camera_path.json")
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
        "gsdit": gsdit_meta_out(traj),
    }
    write_json(data, path)


FORMATS = [
    CameraFormat(
        name="camera-path",
        description="nerfstudio viewer camera_path.json (OpenGL c2w, vertical fov, centred principal point)",
        suffixes=(".json",),
        detect=_detect_camera_path,
        read=_read_camera_path,
        write=_write_camera_path,
    ),
]
