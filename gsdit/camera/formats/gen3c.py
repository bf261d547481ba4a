"""GEN3C's GUI camera path JSON, in (format ``gen3c``).

Layout (GEN3C ``gui/src/camera_path.cu`` ``CameraPath::save/load``, ``gui/include/tiny-cuda-nn/vec_json.h``)::

    {"loop": false, "time": 0.0, "duration_seconds": 3.0, "spline_order": 3,
     "path": [{"R": [qx, qy, qz, qw], "T": [x, y, z], "fov": 50.6, "timestamp": 1.0}, ...]}

Each keyframe is a camera-to-world pose: R the quaternion of its rotation, stored (x, y, z, w) and
normalised on use, T the camera centre (``CameraKeyframe::m()``: columns rot[0], rot[1], rot[2], T).
The axes are OpenCV's (x right, y down, z forward): the GUI's client sends these matrices, inverted, to
the GEN3C model as world-to-camera (``gui/api/api_types.py``) and takes minus their second column as the
up direction (``client.py`` ``adapt_view_to_cameras``). So the poses are used as stored,
``mode="global"``. ``fov`` is vertical, in degrees (``m_fov_axis = 1``), with square pixels:
fx = fy = (H/2)/tan(fov/2) and the principal point at the centre.

Frames: the GUI renders the path by evaluating it at normalised play times u = linspace(0, 1, N)
(``client.py``, Authored camera source); this reader does the same with N = ``ctx.num_frames``, or the
number of keyframes without a clip. Evaluation follows ``eval_camera_path`` exactly: the timestamp
bookkeeping of ``get_pos`` (keyframe i → i+1 is played between timestamp i−1 and i; without ``loop``
the last timestamp is unused), ``get_keyframe`` (clamped, or wrapped with ``loop``), and the spline of
``spline_order``: 0 nearest keyframe, 1 linear, 2 quadratic and 3 cubic uniform **B-splines** (the
curve passes near, not through, the keyframes), blending quaternions (sign-aligned, then normalised),
positions and fov with the same weights. Timestamps that do not strictly increase from > 0 are spaced
evenly, as ``sanitize_keyframes`` does. The file holds no image size: K is in pixels of the clip
(``ctx``) or of :data:`DEFAULT_SIZE` (1280×704, the size GEN3C's server generates). Timestamps are
playback seconds of the path, not source times: ``time`` stays None.
"""

from __future__ import annotations

import bisect
import logging
import math
import re
from pathlib import Path

import numpy as np

from gsdit.camera.formats.base import CameraFormat, ImportContext
from gsdit.camera.formats.common import (
    clip_size,
    is_number,
    json_suffix,
    load_json,
    matrix,
    number,
    quat_xyzw_to_rotation,
)
from gsdit.camera.trajectory import Trajectory, validate_trajectory
from gsdit.errors import InputError

__all__ = ["FORMATS", "DEFAULT_SIZE", "eval_camera_path"]

logger = logging.getLogger(__name__)

DEFAULT_SIZE = (1280, 704)
"""(W, H) of GEN3C's generated video, for K when the clip size is not given."""
_DEFAULT_DURATION = 3.0  # seconds: CameraPath::default_duration_seconds

# A keyframe as the C++ CameraKeyframe: (R quaternion [4] x,y,z,w; T [3]; fov; timestamp).
Key = tuple[np.ndarray, np.ndarray, float, float]


def _detect(path: Path, head: str) -> bool:
    return json_suffix(path) and re.search(r'"path"\s*:\s*\[', head) is not None and '"R"' in head


def _scale(p: Key, f: float) -> Key:  # CameraKeyframe::operator*(float): the timestamp is kept
    return p[0] * f, p[1] * f, p[2] * f, p[3]


def _add(p: Key, q: Key) -> Key:  # CameraKeyframe::operator+: q's rotation on p's hemisphere
    r = q[0] if np.dot(q[0], p[0]) >= 0.0 else -q[0]
    return p[0] + r, p[1] + q[1], p[2] + q[2], q[3]


def _blend(weights: list[float], keys: list[Key]) -> Key:
    acc = _scale(keys[0], weights[0])
    for w, k in zip(weights[1:], keys[1:], strict=True):
        acc = _add(acc, _scale(k, w))
    return acc[0] / np.linalg.norm(acc[0]), acc[1], acc[2], acc[3]


def _spline(order: int, t: float, keys: list[Key]) -> Key:
    if order == 1:
        return _blend([1.0 - t, t], keys)
    if order == 2:
        return _blend([(1 - t) ** 2 * 0.5, (-2.0 * t * t + 2.0 * t + 1.0) * 0.5, t * t * 0.5], keys)
    tt, ttt = t * t, t * t * t
    w = [(1 - t) ** 3 / 6.0, (3 * ttt - 6 * tt + 4) / 6.0, (-3 * ttt + 3 * tt + 3 * t + 1) / 6.0, ttt / 6.0]
    return _blend(w, keys)


def eval_camera_path(keys: list[Key], u: float, order: int, loop: bool) -> Key:
    """The camera of the path at normalised play time ``u`` ∈ [0, 1] (``CameraPath::eval_camera_path``)."""
    n = len(keys)
    ts = [k[3] for k in keys]
    # get_pos: the segment kfidx → kfidx+1 and the fraction t along it
    if n == 1:
        i, t = 0, u
    else:
        playtime = u * (ts[-1] if loop else ts[n - 2])
        i = min(max(bisect.bisect_right(ts, playtime), 0), n - (1 if loop else 2))
        prev = 0.0 if i == 0 else ts[i - 1]
        t = (playtime - prev) / (ts[i] - prev)

    def key(j: int) -> Key:  # get_keyframe
        return keys[(j + n) % n] if loop else keys[min(max(j, 0), n - 1)]

    if order == 0:
        k = key(i + math.floor(t + 0.5))
        return k[0] / np.linalg.norm(k[0]), k[1], k[2], k[3]
    if order == 1:
        return _spline(1, t, [key(i), key(i + 1)])
    if order == 2:
        return _spline(2, t, [key(i - 1), key(i), key(i + 1)])
    return _spline(3, t, [key(i - 1), key(i), key(i + 1), key(i + 2)])


def _keyframes(path: Path, items: list) -> list[Key]:
    keys = []
    for i, el in enumerate(items):
        at = f"{path}: path[{i}]"
        if not isinstance(el, dict):
            raise InputError(f"{at} must be an object with R, T, fov")
        for k in ("R", "T", "fov"):
            if k not in el:
                raise InputError(f"{at}: missing '{k}'")
        q = matrix(el["R"], (4,), f"{at}.R (quaternion [qx, qy, qz, qw])")
        quat_xyzw_to_rotation(q, f"{at}.R")  # refuses a zero quaternion
        T = matrix(el["T"], (3,), f"{at}.T")
        fov = number(el["fov"], f"{at}.fov", positive=True)
        if fov >= 180.0:
            raise InputError(f"{at}.fov must be a vertical field of view below 180 degrees, got {fov:g}")
        stamp = el.get("timestamp", 0.0)
        if not is_number(stamp):
            raise InputError(f"{at}.timestamp must be a number, got {stamp!r}")
        keys.append((q, T, fov, float(stamp)))
    return keys


def _read(path: Path, ctx: ImportContext) -> list[Trajectory]:
    data = load_json(path)
    if not isinstance(data, dict):
        raise InputError(f"{path} must hold a JSON object with 'path' (GEN3C camera path)")
    items = data.get("path")
    if not isinstance(items, list) or not items:
        raise InputError(f"{path}: 'path' must be a non-empty list of keyframes")
    loop = data.get("loop", False)
    if not isinstance(loop, bool):
        raise InputError(f"{path}: loop must be true or false, got {loop!r}")
    order = data.get("spline_order", 3)
    if isinstance(order, bool) or order not in (0, 1, 2, 3):
        raise InputError(f"{path}: spline_order must be 0, 1, 2 or 3, got {order!r}")
    keys = _keyframes(path, items)
    ts = [k[3] for k in keys]
    if not all(math.isfinite(b) and b > a for a, b in zip([0.0, *ts[:-1]], ts, strict=True)):
        logger.warning("%s: timestamps do not increase from > 0; even spacing, as GEN3C does", path)
        n = len(keys)
        keys = [(q, T, f, _DEFAULT_DURATION * (i + 1) / n) for i, (q, T, f, _) in enumerate(keys)]
    N = ctx.num_frames if ctx.num_frames is not None else len(keys)
    if isinstance(N, bool) or not isinstance(N, int | np.integer) or N < 1:
        raise InputError(f"{path}: the number of frames must be a positive integer, got {N!r}")
    W, H = clip_size(ctx, DEFAULT_SIZE, str(path))
    c2w, K = np.tile(np.eye(4), (N, 1, 1)), np.tile(np.eye(3), (N, 1, 1))
    for j, u in enumerate(np.linspace(0.0, 1.0, N) if N > 1 else [0.0]):
        q, T, fov, _ = eval_camera_path(keys, float(u), int(order), loop)
        c2w[j, :3, :3] = quat_xyzw_to_rotation(q, f"{path}: path")
        c2w[j, :3, 3] = T
        f = 0.5 * H / math.tan(math.radians(fov) / 2.0)
        K[j, 0, 0], K[j, 1, 1], K[j, 0, 2], K[j, 1, 2] = f, f, W / 2.0, H / 2.0
    traj = Trajectory(c2w, K, None, "global", path.stem)
    validate_trajectory(traj, where=str(path))
    return [traj]


FORMATS = [
    CameraFormat(
        name="gen3c",
        description="GEN3C GUI camera path JSON (keyframes: quaternion, position, vertical fov; B-spline)",
        suffixes=(".json",),
        detect=_detect,
        read=_read,
    )
]
