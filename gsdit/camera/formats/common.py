"""Small helpers shared by the format modules: JSON and number parsing with one-line errors, rigidity
checks, quaternions, the OpenGL↔OpenCV axis flip, and the image size a reader scales K to.

Every checker takes ``where``: the file and the key or line (``"cams.json: frames[3].transform_matrix"``),
so that the :class:`~gsdit.errors.InputError` it raises is one line naming both.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from gsdit.camera.formats.base import HEAD_BYTES, ExportContext, ImportContext, read_text
from gsdit.camera.se3 import rigidity_error
from gsdit.camera.trajectory import MODES, RIGID_TOL, Trajectory, validate_trajectory
from gsdit.errors import InputError
from gsdit.io.atomic import atomic_path

__all__ = [
    "GL_TO_CV",
    "load_json",
    "is_number",
    "number",
    "matrix",
    "check_rigid",
    "quat_xyzw_to_rotation",
    "rotation_to_quat_xyzw",
    "clip_size",
    "json_suffix",
    "top_level_keys",
    "export_K",
    "export_setup",
    "json_object",
    "whole_pixels",
    "gsdit_meta",
    "gsdit_meta_out",
    "write_json",
    "MAX_JSON_BYTES",
    "finite",
    "rot4",
    "trans4",
    "fit_length",
    "fits_head",
]

GL_TO_CV = np.diag([1.0, -1.0, -1.0, 1.0])
"""Right-multiply a c2w by this to swap OpenGL camera axes (x right, y up, z back) for OpenCV's (x right,
y down, z forward), or back: it is its own inverse."""


def json_suffix(path: Path) -> bool:
    return path.suffix.lower() == ".json"


def top_level_keys(path: Path) -> set[str]:
    """The top-level keys of a JSON object file, for detectors whose keys lie beyond the first bytes
    (empty when the file is not a readable JSON object)."""
    try:
        data = json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, ValueError, RecursionError):
        return set()
    return set(data) if isinstance(data, dict) else set()


MAX_JSON_BYTES = 64 * 1024 * 1024
"""Larger JSON files are refused before parsing (no camera path of 100k frames is that big)."""


def load_json(path: Path) -> object:
    """The parsed JSON of ``path``; one line naming the file and the line of a syntax error (or its size)."""
    path = Path(path)
    try:
        size = path.stat().st_size
    except FileNotFoundError:
        raise InputError(f"trajectory file not found: {path}") from None
    if size > MAX_JSON_BYTES:
        raise InputError(f"{path}: {size} bytes is too large for a camera-path JSON")
    text = read_text(path)
    try:
        return json.loads(text)
    except json.JSONDecodeError as e:
        raise InputError(f"{path} is not valid JSON (line {e.lineno}: {e.msg})") from None
    except RecursionError:
        raise InputError(f"{path} is not valid JSON (nested too deeply)") from None


def is_number(v: object) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


def number(v: object, where: str, positive: bool = False) -> float:
    """``v`` as a finite float (``positive``: > 0), else InputError naming ``where``."""
    if not is_number(v):
        raise InputError(f"{where} must be a number, got {_show(v)}")
    x = float(v)
    if not math.isfinite(x):
        raise InputError(f"{where} must be finite, got {x}")
    if positive and x <= 0:
        raise InputError(f"{where} must be positive, got {x:g}")
    return x


def matrix(v: object, shape: tuple[int, ...], where: str) -> np.ndarray:
    """A nested list (or flat list with ``len == prod(shape)``) of finite numbers as a float64 array."""
    arr = _nested(v, shape)
    if arr is None:
        flat = int(np.prod(shape))
        if isinstance(v, list) and len(v) == flat and all(is_number(x) for x in v) and len(shape) > 1:
            arr = np.array(v, dtype=np.float64).reshape(shape)
        else:
            dims = "x".join(str(n) for n in shape)
            raise InputError(f"{where} must be a {dims} list of numbers, got {_show(v)}")
    if not np.all(np.isfinite(arr)):
        raise InputError(f"{where} has non-finite values (NaN or inf)")
    return arr


def _nested(v: object, shape: tuple[int, ...]) -> np.ndarray | None:
    if len(shape) == 1:
        if isinstance(v, list) and len(v) == shape[0] and all(is_number(x) for x in v):
            return np.array(v, dtype=np.float64)
        return None
    if not (isinstance(v, list) and len(v) == shape[0]):
        return None
    rows = [_nested(r, shape[1:]) for r in v]
    return None if any(r is None for r in rows) else np.stack(rows)


def _show(v: object, limit: int = 60) -> str:
    s = repr(v)
    return s if len(s) <= limit else s[: limit - 3] + "..."


def check_rigid(T: np.ndarray, where: str, tol: float = RIGID_TOL) -> np.ndarray:
    """``T`` [4, 4] if it is a rigid transform (as :func:`validate_trajectory` checks), else InputError."""
    orth, det, row = rigidity_error(T)
    if max(orth, det, row) > tol:
        if not np.all(np.isfinite(T)):
            raise InputError(f"{where} has non-finite values (NaN or inf)")
        raise InputError(
            f"{where} is not a rigid transform (|RᵀR − I| = {orth:.2g}, det R = "
            f"{np.linalg.det(T[:3, :3]):.6g}, last row {np.round(T[3], 6).tolist()})"
        )
    return T


def quat_xyzw_to_rotation(q: np.ndarray, where: str) -> np.ndarray:  # [4] (x, y, z, w) -> [3, 3]
    """Rotation of the quaternion (x, y, z, w), normalised first (as glm's ``to_mat3(normalize(q))``)."""
    q = np.asarray(q, dtype=np.float64).reshape(4)
    n = float(np.linalg.norm(q))
    if not math.isfinite(n) or n < 1e-8:
        raise InputError(f"{where} must be a non-zero quaternion [qx, qy, qz, qw], got {q.tolist()}")
    x, y, z, w = q / n
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def rotation_to_quat_xyzw(R: np.ndarray) -> np.ndarray:  # [3, 3] -> [4] (x, y, z, w), w >= 0
    """Unit quaternion (x, y, z, w) of a rotation matrix (Shepperd's method, numerically stable)."""
    R = np.asarray(R, dtype=np.float64)
    tr = float(np.trace(R))
    if tr > 0:
        s = 2.0 * math.sqrt(tr + 1.0)
        q = [(R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s, 0.25 * s]
    else:
        i = int(np.argmax(np.diag(R)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * math.sqrt(max(1.0 + R[i, i] - R[j, j] - R[k, k], 1e-300))
        q = [0.0, 0.0, 0.0, (R[k, j] - R[j, k]) / s]
        q[i] = 0.25 * s
        q[j] = (R[j, i] + R[i, j]) / s
        q[k] = (R[k, i] + R[i, k]) / s
    q = np.array(q)
    q /= np.linalg.norm(q)
    return -q if q[3] < 0 else q


def clip_size(ctx: ImportContext, default: tuple[int, int], what: str) -> tuple[int, int]:
    """(W, H) the reader's K refers to: the clip's (``ctx``) when known, else the format's ``default``.

    ``what`` names the format in the message of a half-given size.
    """
    if ctx.width is None and ctx.height is None:
        return default
    if ctx.width is None or ctx.height is None:
        raise InputError(f"{what}: give both the clip's width and height, got {ctx.width}x{ctx.height}")
    w, h = ctx.width, ctx.height
    if any(isinstance(v, bool) or not isinstance(v, int | np.integer) for v in (w, h)):
        raise InputError(f"{what}: the clip size must be whole pixels, got {w}x{h}")
    if w <= 0 or h <= 0:
        raise InputError(f"{what}: the clip size must be positive, got {w}x{h}")
    return int(w), int(h)


def export_K(traj: Trajectory, ctx: ExportContext, where: str, fmt: str) -> np.ndarray:  # [T, 3, 3]
    """The K a writer stores: the trajectory's, else the source K of ``ctx``; refused with skew."""
    if traj.K is not None:
        K = traj.K
    elif ctx.K is not None:
        K = np.repeat(np.asarray(ctx.K, dtype=np.float64)[None], len(traj), axis=0)
    else:
        raise InputError(f"{where}: {fmt} stores intrinsics, and the trajectory keeps the source K: give it")
    skew = np.abs(K[:, 0, 1]) > 1e-9 * K[:, 0, 0]
    if skew.any():
        raise InputError(f"{where}: {fmt} has no skew, and frame {int(np.argmax(skew))}'s K has one")
    return K


def export_setup(traj: Trajectory, ctx: ExportContext, path: Path, fmt: str) -> tuple[int, int, np.ndarray]:
    """What every writer starts from: the trajectory checked, the image size (W, H) and the K to store."""
    validate_trajectory(traj)
    W, H = clip_size(ImportContext(width=ctx.width, height=ctx.height), (0, 0), str(path))
    return W, H, export_K(traj, ctx, str(path), fmt)


def json_object(data: object, path: Path, what: str) -> dict:
    """``data`` if it is a JSON object, else one line saying what ``path`` should hold."""
    if not isinstance(data, dict):
        raise InputError(f"{path} must hold a JSON object ({what})")
    return data


def whole_pixels(v: object, where: str) -> int:
    """A positive whole number (an image size; 640.0 is accepted as 640)."""
    x = number(v, where, positive=True)
    if x != int(x):
        raise InputError(f"{where} must be a whole number of pixels, got {x:g}")
    return int(x)


def gsdit_meta(data: dict, path: Path, T: int) -> tuple[str, str | None, np.ndarray | None]:
    """mode, name and time from the ``"gsdit"`` key gsdit's JSON writers add to another tool's file
    (``"global"``, None, None without it)."""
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


def gsdit_meta_out(traj: Trajectory) -> dict:
    """The ``"gsdit"`` key of a written file: what the tool's own fields cannot hold."""
    meta: dict = {"name": traj.name, "mode": traj.mode}
    if traj.time is not None:
        meta["time"] = traj.time.tolist()
    return meta


def write_json(data: dict, path: Path) -> None:
    """``data`` as indented JSON (no NaN), atomically."""
    text = json.dumps(data, indent=2, allow_nan=False)
    with atomic_path(path) as tmp:
        tmp.write_text(text + "\n")


def finite(value: object, where: str, positive: bool = False) -> float:
    """:func:`number`, worded "must be a finite (positive) number" whatever is wrong."""
    try:
        return number(value, where, positive)
    except InputError:
        kind = "a finite positive number" if positive else "a finite number"
        raise InputError(f"{where} must be {kind}, got {value!r}") from None


def rot4(axis: str, deg: float) -> np.ndarray:  # [4, 4]
    """Rotation by ``deg`` degrees about the x, y or z axis (right-hand rule), as a 4×4 transform.

    Rx = [[1,0,0],[0,c,−s],[0,s,c]], Ry = [[c,0,s],[0,1,0],[−s,0,c]], Rz = [[c,−s,0],[s,c,0],[0,0,1]].
    """
    a = math.radians(deg)
    c, s = math.cos(a), math.sin(a)
    i, j = {"x": (1, 2), "y": (2, 0), "z": (0, 1)}[axis]
    T = np.eye(4)
    T[i, i], T[i, j], T[j, i], T[j, j] = c, -s, s, c
    return T


def trans4(x: float, y: float, z: float) -> np.ndarray:  # [4, 4]
    """Translation by (x, y, z) as a 4×4 transform."""
    T = np.eye(4)
    T[:3, 3] = (x, y, z)
    return T


def fit_length(traj: Trajectory, num_frames: int | None) -> Trajectory:
    """``traj`` resampled (geodesically, :meth:`Trajectory.resample`) to ``num_frames`` when that is given."""
    if num_frames is None or num_frames == len(traj):
        return traj
    return traj.resample(num_frames)


def fits_head(path: Path) -> bool:
    """True when the whole file is within the bytes a detector sees (small text formats)."""
    try:
        return Path(path).stat().st_size <= HEAD_BYTES
    except OSError:
        return False
