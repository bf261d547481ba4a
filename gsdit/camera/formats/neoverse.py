"""NeoVerse trajectory JSON (``docs/trajectory_format.md``; read as ``diffsynth/utils/auxiliary.py``'s
``CameraTrajectory.from_json`` reads it).

Common fields: ``mode`` (``relative``: T_target = T_source · T_traj, gsdit's relative mode; ``global``: the
poses in NeoVerse's world, the first source camera), ``num_frames`` (81), ``zoom_ratio`` (1.0: fx and fy of
frame t scaled by linspace(1, zoom_ratio, T)[t], principal point kept; needs the clip's K), ``name``.
The path is one of:

- ``keyframes``: ``[{"0": [ops]}, ..., {"<num_frames−1>": [ops]}]``, integer frame keys ascending from 0
  to num_frames − 1, each op a single-key ``{type: params}``. The ops of a keyframe are multiplied in list
  order and the result is multiplied onto the pose accumulated over the earlier keyframes; between
  keyframes rotations are SLERPed and positions linear (scipy ``Slerp`` / ``np.interp``, as NeoVerse).
  Ops (OpenCV camera frame, matrices as in ``_get_camera_matrix``): ``pan_right``/``pan_left`` Ry(±angle),
  ``tilt_up``/``tilt_down`` Rx(±angle) (+ looks up), ``move_right``/``move_left`` ±x, ``boom_down``/
  ``boom_up`` ±y, ``push_in``/``pull_out`` ±z by ``distance``, ``orbit_right``/``orbit_left`` an arc of
  ±angle about the point ``orbit_radius`` ahead (x = r sin θ, z = r (1 − cos θ), view Ry(−θ)), ``static``.
  Defaults as NeoVerse's JSON reader applies them: angle **30**, distance 0.1, orbit_radius **0.5** (the
  15 / 1.0 of the docs are those of its ``--trajectory`` presets, which always pass their parameters).
- ``trajectory: {"frame_indices": [...], "frame_matrices": [4×4 OpenCV c2w, ...]}``: used as is when there
  are num_frames of them, else interpolated at normalised times index / last index (SLERP, linear).
- ``trajectory: {"file": "x.npz"}`` holding ``frame_indices`` (N,) and ``frame_matrices`` (N, 4, 4), read
  with ``allow_pickle=False``; the path is relative to the JSON and may not leave its folder (NeoVerse
  resolves it from its working directory, as in its example ``examples/trajectories/custom.npz``; a path
  that is not found beside the JSON by its folders is looked up by its file name there).

``ImportContext.num_frames`` resamples the result geodesically when it differs from the file's count.
"""

from __future__ import annotations

import json
import logging
import zipfile
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from gsdit.camera.formats.base import CameraFormat, ImportContext
from gsdit.camera.formats.common import MAX_JSON_BYTES, finite, fit_length, load_json, rot4, trans4
from gsdit.camera.se3 import rigidity_error
from gsdit.camera.trajectory import MODES, RIGID_TOL, Trajectory
from gsdit.errors import InputError
from gsdit.utils.names import inside

__all__ = ["FORMATS", "OPERATIONS", "operation_matrix", "compose_keyframes", "interpolate_sparse"]

logger = logging.getLogger(__name__)

OPERATIONS = (
    "pan_left", "pan_right", "tilt_up", "tilt_down", "move_left", "move_right", "push_in", "pull_out",
    "boom_up", "boom_down", "orbit_left", "orbit_right", "static",
)  # fmt: skip
_DEFAULTS = {"angle": 30.0, "distance": 0.1, "orbit_radius": 0.5}
_MOVES = {"move_left": (0, -1), "move_right": (0, 1), "boom_up": (1, -1), "boom_down": (1, 1),
          "push_in": (2, 1), "pull_out": (2, -1)}  # fmt: skip


def operation_matrix(
    op: str, angle: float = 30.0, distance: float = 0.1, orbit_radius: float = 0.5
) -> np.ndarray:
    """The 4×4 camera motion of one NeoVerse operation (angle in degrees)."""
    if op in _MOVES:
        axis, sign = _MOVES[op]
        t = [0.0, 0.0, 0.0]
        t[axis] = sign * distance
        return trans4(*t)
    sign = -1.0 if op in ("pan_left", "tilt_down", "orbit_left") else 1.0
    if op in ("pan_left", "pan_right"):
        return rot4("y", sign * angle)
    if op in ("tilt_up", "tilt_down"):
        return rot4("x", sign * angle)
    if op in ("orbit_left", "orbit_right"):
        th = np.radians(sign * angle)
        T = rot4("y", -sign * angle)
        T[0, 3], T[2, 3] = orbit_radius * np.sin(th), orbit_radius * (1.0 - np.cos(th))
        return T
    return np.eye(4)  # static


def _dense(times: np.ndarray, poses: np.ndarray, num_frames: int) -> np.ndarray:  # -> [num_frames, 4, 4]
    """SLERP rotations and interpolate positions linearly at u = linspace(0, 1, num_frames)."""
    u = np.linspace(0.0, 1.0, num_frames)
    out = np.tile(np.eye(4), (num_frames, 1, 1))
    out[:, :3, :3] = Slerp(times, Rotation.from_matrix(poses[:, :3, :3]))(u).as_matrix()
    out[:, :3, 3] = np.stack([np.interp(u, times, poses[:, i, 3]) for i in range(3)], axis=1)
    return out


def compose_keyframes(keyframes: list[tuple[int, list[tuple[str, dict]]]], num_frames: int) -> np.ndarray:
    """NeoVerse's keyframe composition: accumulate each keyframe's ops, then SLERP/linear between them."""
    acc = np.eye(4)
    times, poses = [], []
    for frame, ops in keyframes:
        delta = np.eye(4)
        for op, params in ops:
            delta = delta @ operation_matrix(op, **{**_DEFAULTS, **params})
        acc = acc @ delta
        times.append(frame / max(num_frames - 1, 1))
        poses.append(acc.copy())
    return _dense(np.array(times), np.stack(poses), num_frames)


def interpolate_sparse(indices: np.ndarray, matrices: np.ndarray, num_frames: int) -> np.ndarray:
    """NeoVerse's sparse matrices: as given when there are ``num_frames``, else SLERP/linear at idx / last."""
    if len(indices) == num_frames:
        return matrices.copy()
    return _dense(indices / indices[-1], matrices, num_frames)


def _int(value: object, where: str, low: int = 0) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < low:
        raise InputError(f"{where} must be an integer >= {low}, got {value!r}")
    return int(value)


def _keyframes(data: object, num_frames: int, where: str) -> list[tuple[int, list[tuple[str, dict]]]]:
    if not isinstance(data, list) or len(data) < 2:
        raise InputError(f"{where} must be a list of at least 2 keyframes")
    out = []
    for i, kf in enumerate(data):
        at = f"{where}[{i}]"
        if not isinstance(kf, dict) or len(kf) != 1:
            raise InputError(f'{at} must be a single-key object {{"<frame>": [operations]}}')
        key, ops = next(iter(kf.items()))
        try:
            frame = int(key)
        except ValueError:
            raise InputError(f"{at}: key must be an integer frame index, got {key!r}") from None
        if not 0 <= frame < num_frames:
            raise InputError(f"{at}: frame {frame} lies outside [0, {num_frames - 1}]")
        if out and frame <= out[-1][0]:
            raise InputError(f"{at}: frame {frame} does not come after frame {out[-1][0]}")
        if not isinstance(ops, list) or not ops:
            raise InputError(f"{at}: operations must be a non-empty list")
        parsed = []
        for j, op in enumerate(ops):
            oat = f"{at}.{key}[{j}]"
            if not isinstance(op, dict) or len(op) != 1:
                raise InputError(f'{oat} must be a single-key object {{"<operation>": {{parameters}}}}')
            name, params = next(iter(op.items()))
            if name not in OPERATIONS:
                raise InputError(
                    f"{oat}: unknown operation {name!r}; expected one of {', '.join(OPERATIONS)}"
                )
            if not isinstance(params, dict):
                raise InputError(f"{oat}.{name} must be an object of parameters")
            for p, v in params.items():
                if p not in _DEFAULTS:
                    raise InputError(f"{oat}.{name}: unknown parameter {p!r} (angle, distance, orbit_radius)")
                finite(v, f"{oat}.{name}.{p}")
            parsed.append((name, {p: float(v) for p, v in params.items()}))
        out.append((frame, parsed))
    if out[0][0] != 0 or out[-1][0] != num_frames - 1:
        raise InputError(
            f"{where}: the first keyframe must be 0 and the last {num_frames - 1} (num_frames − 1)"
        )
    return out


def _npz(path: Path, rel: object) -> tuple[object, object]:
    where = f"{path}: trajectory.file"
    if not isinstance(rel, str):
        raise InputError(f"{where} must be a relative path string, got {rel!r}")
    npz = inside(path.parent, rel, where)
    if not npz.is_file() and (path.parent / Path(rel).name).is_file():
        logger.warning("%s: %s not found beside the JSON; using %s", where, rel, Path(rel).name)
        npz = inside(path.parent, Path(rel).name, where)
    if not npz.is_file():
        raise InputError(f"{where}: {npz} not found")
    try:
        with np.load(npz, allow_pickle=False) as z:
            missing = [k for k in ("frame_indices", "frame_matrices") if k not in z.files]
            if missing:
                raise InputError(f"{npz}: missing array {missing[0]!r} (needs frame_indices, frame_matrices)")
            return z["frame_indices"], z["frame_matrices"]
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as e:
        if isinstance(e, InputError):
            raise
        raise InputError(f"{npz}: not a readable .npz of arrays ({type(e).__name__})") from None


def _sparse(path: Path, traj: object, num_frames: int) -> np.ndarray:
    where = f"{path}: trajectory"
    if not isinstance(traj, dict):
        raise InputError(f"{where} must be an object with frame_indices and frame_matrices, or file")
    if "file" in traj:
        idx, mats = _npz(path, traj["file"])
        src = "trajectory.file"
    else:
        for key in ("frame_indices", "frame_matrices"):
            if key not in traj:
                raise InputError(f"{where}: missing {key!r}")
        idx, mats = traj["frame_indices"], traj["frame_matrices"]
        src = "trajectory"
        if not isinstance(idx, list) or not all(isinstance(i, int) and not isinstance(i, bool) for i in idx):
            raise InputError(f"{where}.frame_indices must be a list of integers")
        if not isinstance(mats, list) or not all(isinstance(m, list) for m in mats):
            raise InputError(f"{where}.frame_matrices must be a list of 4x4 nested lists")
    try:
        idx = np.asarray(idx)
        mats = np.array(mats, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"{path}: {src}.frame_matrices must hold 4x4 matrices of numbers") from None
    if idx.ndim != 1 or not np.issubdtype(idx.dtype, np.integer) or len(idx) < 2:
        raise InputError(f"{path}: {src}.frame_indices must be at least 2 integers, got shape {idx.shape}")
    if mats.shape != (len(idx), 4, 4):
        raise InputError(
            f"{path}: {src}.frame_matrices must be [{len(idx)},4,4] (one per index), got {mats.shape}"
        )
    if idx[0] != 0 or np.any(np.diff(idx) <= 0):
        raise InputError(f"{path}: {src}.frame_indices must start at 0 and increase, got {idx.tolist()}")
    for i, m in enumerate(mats):
        if max(rigidity_error(m)) > RIGID_TOL:
            bad = "has non-finite values" if not np.all(np.isfinite(m)) else "is not a rigid c2w"
            raise InputError(f"{path}: {src}.frame_matrices[{i}] {bad}")
    return interpolate_sparse(idx.astype(np.float64), mats, num_frames)


def _read(path: Path, ctx: ImportContext) -> list[Trajectory]:
    data = load_json(path)
    if not isinstance(data, dict):
        raise InputError(f"{path}: expected a JSON object with 'keyframes' or 'trajectory'")
    mode = data.get("mode", "relative")
    if mode not in MODES:
        raise InputError(f"{path}: mode must be 'relative' or 'global', got {mode!r}")
    num_frames = _int(data.get("num_frames", 81), f"{path}: num_frames", low=2)
    zoom = finite(data.get("zoom_ratio", 1.0), f"{path}: zoom_ratio", positive=True)
    name = data.get("name", path.stem)
    if not isinstance(name, str):
        raise InputError(f"{path}: name must be a string, got {name!r}")
    if "keyframes" in data:
        c2w = compose_keyframes(_keyframes(data["keyframes"], num_frames, f"{path}: keyframes"), num_frames)
    elif "trajectory" in data:
        c2w = _sparse(path, data["trajectory"], num_frames)
    else:
        raise InputError(f"{path}: needs 'keyframes' or 'trajectory'")
    traj = fit_length(Trajectory(c2w, None, None, mode, name), ctx.num_frames)
    if zoom != 1.0:
        if ctx.K is None:
            raise InputError(
                f"{path}: zoom_ratio {zoom:g} scales the clip's focal length; it needs the clip's K"
            )
        ratio = np.linspace(1.0, zoom, len(traj))
        K = np.repeat(np.asarray(ctx.K, dtype=np.float64).reshape(1, 3, 3), len(traj), axis=0)
        K[:, 0, 0] *= ratio
        K[:, 1, 1] *= ratio
        traj = Trajectory(traj.c2w, K, None, mode, name)
    return [traj]


def _detect(path: Path, head: str) -> bool:
    if path.suffix.lower() != ".json" or '"gsdit-trajectory"' in head or '"camera_path"' in head:
        return False
    if '"keyframes"' not in head and '"trajectory"' not in head:
        return False
    try:
        if path.stat().st_size > MAX_JSON_BYTES:
            return False
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return False
    if not isinstance(data, dict):
        return False
    kfs, traj = data.get("keyframes"), data.get("trajectory")
    if isinstance(kfs, list) and kfs and all(isinstance(k, dict) and len(k) == 1 for k in kfs):
        return all(next(iter(k)).strip().isdigit() and isinstance(next(iter(k.values())), list) for k in kfs)
    return isinstance(traj, dict) and bool({"file", "frame_indices", "frame_matrices"} & set(traj))


FORMATS = [
    CameraFormat(
        name="neoverse",
        description="NeoVerse trajectory JSON (keyframed operations, sparse OpenCV c2w or an npz of them)",
        suffixes=(".json",),
        detect=_detect,
        read=_read,
    )
]
