"""Camera trajectories: per-frame pose and intrinsics of the new camera, and the trajectory.json format.

A trajectory is the new camera of every output frame t (DESIGN.md):
- ``relative`` mode: ``c2w[t]`` is the pose of the new camera in the coordinates of the source camera at
  the same time, an offset from it (identity everywhere reproduces the input view);
- ``global`` mode: ``c2w[t]`` is an absolute pose in the clip's world frame (needs a posed clip).
"The same time" is the frame's source time: ``time[t]`` when the trajectory re-times the clip, else t.
The renderer needs the new camera in source-camera coordinates, :meth:`Trajectory.camera_from_source`:
for a point X in source-camera-s coordinates (s the source time of output frame t), the new camera sees
X_new = inv(P[t]) · X with P[t] = c2w[t] (relative) or inv(src_c2w[s]) · c2w[t] (global).

File format (``trajectory.json``, written atomically)::

    {"format": "gsdit-trajectory", "version": 1, "mode": "relative" | "global", "name": "...",
     "frames": [{"c2w": 4x4, "K": 3x3 (optional), "time": float (optional)}, ...]}
"""

from __future__ import annotations

import json
import logging
import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gsdit.camera.intrinsics import validate_K
from gsdit.camera.se3 import interpolate_se3, invert_se3, rigidity_error
from gsdit.errors import InputError
from gsdit.io.atomic import atomic_path

__all__ = [
    "FORMAT",
    "VERSION",
    "MODES",
    "RIGID_TOL",
    "Trajectory",
    "save_trajectory",
    "load_trajectory",
    "validate_trajectory",
]

logger = logging.getLogger(__name__)

FORMAT = "gsdit-trajectory"
VERSION = 1
MODES = ("relative", "global")
RIGID_TOL = 1e-4
"""Tolerance on |RᵀR − I|, |det R − 1| and the last row of a pose (JSON written with ~6 decimals passes)."""

_FRAME_KEYS = ("c2w", "K", "time")


@dataclass
class Trajectory:
    """The new camera of each output frame (T frames), in ``relative`` or ``global`` mode."""

    c2w: np.ndarray  # [T, 4, 4] float64 camera-to-source-camera (relative) or camera-to-world (global)
    K: np.ndarray | None = None  # [T, 3, 3] float64 per-frame intrinsics, or None = keep the source K
    time: np.ndarray | None = None  # [T] float64 source time per frame (re-timing), None = frame index
    mode: str = "relative"  # "relative" | "global"
    name: str = "custom"

    def __post_init__(self) -> None:
        try:
            self.c2w = np.array(self.c2w, dtype=np.float64)
        except (TypeError, ValueError):
            raise InputError(f"trajectory '{self.name}': c2w must be a [T,4,4] array of numbers") from None
        if self.c2w.ndim == 2:
            self.c2w = self.c2w[None]
        if self.c2w.ndim != 3 or self.c2w.shape[1:] != (4, 4):
            raise InputError(f"trajectory '{self.name}': c2w must be [T,4,4], got {self.c2w.shape}")
        T = self.c2w.shape[0]
        if self.K is not None:
            self.K = np.array(self.K, dtype=np.float64)
            if self.K.shape == (3, 3):
                self.K = np.repeat(self.K[None], T, axis=0)
            if self.K.shape != (T, 3, 3):
                raise InputError(
                    f"trajectory '{self.name}': K must be [{T},3,3] or [3,3], got {self.K.shape}"
                )
        if self.time is not None:
            self.time = np.array(self.time, dtype=np.float64).reshape(-1)
            if self.time.shape != (T,):
                raise InputError(
                    f"trajectory '{self.name}': time must have {T} entries, got {self.time.size}"
                )

    def __len__(self) -> int:
        return int(self.c2w.shape[0])

    def intrinsics(self, K_src: np.ndarray) -> np.ndarray:  # K_src: [3, 3] or [T, 3, 3] -> [T, 3, 3]
        """Per-frame intrinsics of the new camera: the trajectory's own K, or the source K repeated."""
        if self.K is not None:
            return self.K.copy()
        K_src = np.asarray(K_src, dtype=np.float64)
        if K_src.shape == (3, 3):
            return np.repeat(K_src[None], len(self), axis=0)
        if K_src.shape == (len(self), 3, 3):
            return K_src.copy()
        raise InputError(f"source K must be [3,3] or [{len(self)},3,3], got {K_src.shape}")

    def source_times(self) -> np.ndarray:  # [T] float64
        """The source time of each output frame: ``time`` if the trajectory re-times the clip, else t."""
        return self.time.copy() if self.time is not None else np.arange(len(self), dtype=np.float64)

    def _source_poses(self, src_c2w: np.ndarray | None) -> np.ndarray:  # [T, 4, 4]
        """Source camera pose at each frame's source time (geodesic interpolation at fractional times)."""
        if src_c2w is None:
            raise InputError("global trajectory needs a posed clip (c2w)")
        src = np.asarray(src_c2w, dtype=np.float64)
        if src.ndim != 3 or src.shape[1:] != (4, 4):
            raise InputError(f"source c2w must be [N,4,4], got {src.shape}")
        n = src.shape[0]
        if self.time is None:
            if n != len(self):
                raise InputError(f"trajectory '{self.name}' has {len(self)} frames, the clip has {n} poses")
            return src.copy()
        s = self.time
        if np.any(s < 0) or np.any(s > n - 1):
            raise InputError(
                f"trajectory '{self.name}': source times must lie in [0, {n - 1}] for a {n}-frame clip"
            )
        out = np.empty((len(self), 4, 4))
        for t, st in enumerate(s):
            i0 = min(int(math.floor(st)), n - 1)
            a = float(st - i0)
            out[t] = src[i0] if a == 0.0 else interpolate_se3(src[i0], src[i0 + 1], a)
        return out

    def camera_from_source(self, src_c2w: np.ndarray | None = None) -> np.ndarray:  # [T, 4, 4]
        """Pose of the new camera in the coordinates of the source camera at each frame's source time.

        This is the transform the renderer applies: X_new = inv(P[t]) · X_src. Relative mode: P = c2w.
        Global mode: P[t] = inv(src_c2w[s_t]) · c2w[t]; ``src_c2w`` [N,4,4] is then required.
        """
        if self.mode == "relative":
            return self.c2w.copy()
        if self.mode != "global":
            raise InputError(f"trajectory '{self.name}': unknown mode {self.mode!r}; expected one of {MODES}")
        return invert_se3(self._source_poses(src_c2w)) @ self.c2w

    def to_relative(self, src_c2w: np.ndarray | None = None) -> Trajectory:
        """The same cameras as a relative-mode trajectory (offsets from the source camera)."""
        return Trajectory(self.camera_from_source(src_c2w), self.K, self.time, "relative", self.name)

    def to_global(self, src_c2w: np.ndarray) -> Trajectory:
        """The same cameras as absolute poses in the clip's world frame: c2w_w[t] = src_c2w[s_t] · c2w[t]."""
        if self.mode == "global":
            return Trajectory(self.c2w, self.K, self.time, "global", self.name)
        return Trajectory(self._source_poses(src_c2w) @ self.c2w, self.K, self.time, "global", self.name)

    def resample(self, num_frames: int) -> Trajectory:
        """The trajectory stretched to ``num_frames`` frames over the same normalised progress u ∈ [0, 1].

        Output frame j sits at u = j/(num_frames−1) of the path; poses are interpolated geodesically
        (:func:`interpolate_se3`), K and time linearly. Meant for presets and hand-made paths; it does not
        keep sample-exact features (the middle-frame peak of an arcball survives only for matching parity).
        """
        num_frames = _check_num_frames(num_frames)
        T = len(self)
        x = np.linspace(0.0, T - 1.0, num_frames) if num_frames > 1 else np.zeros(1)
        i0 = np.minimum(np.floor(x).astype(int), max(T - 2, 0))
        a = x - i0
        if T == 1:
            i0, a = np.zeros(num_frames, dtype=int), np.zeros(num_frames)
        i1 = np.minimum(i0 + 1, T - 1)
        c2w = np.stack(
            [interpolate_se3(self.c2w[p], self.c2w[q], float(w)) for p, q, w in zip(i0, i1, a, strict=True)]
        )
        K = None if self.K is None else (1.0 - a)[:, None, None] * self.K[i0] + a[:, None, None] * self.K[i1]
        time = None if self.time is None else (1.0 - a) * self.time[i0] + a * self.time[i1]
        return Trajectory(c2w, K, time, self.mode, self.name)


def _check_num_frames(num_frames: int) -> int:
    if isinstance(num_frames, bool) or not isinstance(num_frames, int | np.integer) or num_frames < 1:
        raise InputError(f"number of frames must be a positive integer, got {num_frames!r}")
    return int(num_frames)


def validate_trajectory(traj: Trajectory, num_frames: int | None = None, where: str | None = None) -> None:
    """Raise InputError (one line naming ``where``, the frame and the field) unless ``traj`` is usable.

    Checks: known mode; at least one frame; finite rigid poses (orthonormal rotation with det +1 and last
    row [0,0,0,1] within ``RIGID_TOL``); valid K (finite, positive focal lengths); finite times. With
    ``num_frames`` (the clip length): without re-timing the frame counts must agree; with ``time`` every
    source time must lie within the clip, [0, num_frames − 1], and the count is free (slow motion etc.).
    """
    where = where or f"trajectory '{traj.name}'"
    if traj.mode not in MODES:
        raise InputError(f"{where}: unknown mode {traj.mode!r}; expected 'relative' or 'global'")
    T = len(traj)
    if T == 0:
        raise InputError(f"{where} has no frames")
    c2w = traj.c2w
    finite = np.all(np.isfinite(c2w), axis=(1, 2))
    if not finite.all():
        raise InputError(f"{where}: frame {int(np.argmin(finite))}: c2w has non-finite values (NaN or inf)")
    for t in range(T):
        orth, det, row = rigidity_error(c2w[t])
        if max(orth, det, row) > RIGID_TOL:
            raise InputError(
                f"{where}: frame {t}: c2w is not a rigid transform (|RᵀR − I| = {orth:.2g}, "
                f"det R = {np.linalg.det(c2w[t, :3, :3]):.6g}, last row {c2w[t, 3].tolist()})"
            )
    if traj.K is not None:
        for t in range(T):
            validate_K(traj.K[t], where=f"{where}: frame {t}: K")
    if traj.time is not None:
        finite = np.isfinite(traj.time)
        if not finite.all():
            raise InputError(f"{where}: frame {int(np.argmin(finite))}: time is not finite")
    if num_frames is not None:
        num_frames = _check_num_frames(num_frames)
        if traj.time is None and T != num_frames:
            raise InputError(f"{where} has {T} frames, the clip has {num_frames}")
        if traj.time is not None:
            bad = (traj.time < 0) | (traj.time > num_frames - 1)
            if bad.any():
                t = int(np.argmax(bad))
                raise InputError(
                    f"{where}: frame {t}: time {traj.time[t]:g} lies outside the clip [0, {num_frames - 1}]"
                )


def _frame_json(traj: Trajectory, t: int) -> str:
    frame: dict = {"c2w": traj.c2w[t].tolist()}
    if traj.K is not None:
        frame["K"] = traj.K[t].tolist()
    if traj.time is not None:
        frame["time"] = float(traj.time[t])
    return json.dumps(frame, allow_nan=False)


def save_trajectory(traj: Trajectory, path: str | os.PathLike) -> None:
    """Write ``traj`` as trajectory.json (DESIGN.md schema, one frame per line), atomically.

    Floats are written with Python's shortest round-trip repr, so :func:`load_trajectory` gives back the
    exact same arrays. The trajectory is validated first: an invalid one is never written.
    """
    validate_trajectory(traj)
    head = [f'"{k}": {json.dumps(v)}' for k, v in (("format", FORMAT), ("version", VERSION))]
    head += [f'"mode": {json.dumps(traj.mode)}', f'"name": {json.dumps(traj.name)}']
    frames = ",\n".join("    " + _frame_json(traj, t) for t in range(len(traj)))
    text = "{\n  " + ",\n  ".join(head) + ',\n  "frames": [\n' + frames + "\n  ]\n}\n"
    with atomic_path(path) as tmp:
        tmp.write_text(text)


def _is_number(v: object) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


def _matrix(value: object, n: int, where: str) -> np.ndarray:
    ok = (
        isinstance(value, list)
        and len(value) == n
        and all(isinstance(r, list) and len(r) == n and all(_is_number(v) for v in r) for r in value)
    )
    if not ok:
        raise InputError(f"{where} must be a {n}x{n} nested list of numbers")
    return np.array(value, dtype=np.float64)


def load_trajectory(path: str | os.PathLike, num_frames: int | None = None) -> Trajectory:
    """Read and validate a trajectory.json (see :func:`validate_trajectory`; ``num_frames`` = clip length).

    Every problem raises InputError with one line naming the file, the frame and the field.
    """
    path = Path(path)
    where = str(path)
    if not path.is_file():
        raise InputError(f"trajectory file {where} not found")
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except json.JSONDecodeError as e:
        raise InputError(f"{where} is not valid JSON (line {e.lineno}: {e.msg})") from None
    except UnicodeDecodeError:
        raise InputError(f"{where} is not valid JSON (not UTF-8 text)") from None
    if not isinstance(data, dict):
        raise InputError(f'{where} must hold a JSON object with "format": "{FORMAT}"')
    if data.get("format") != FORMAT:
        raise InputError(f"{where}: format must be '{FORMAT}', got {data.get('format')!r}")
    version = data.get("version")
    if not _is_number(version) or version != VERSION:
        raise InputError(f"{where}: unsupported version {version!r} (this gsdit reads version {VERSION})")
    mode = data.get("mode")
    if mode not in MODES:
        raise InputError(f"{where}: unknown mode {mode!r}; expected 'relative' or 'global'")
    name = data.get("name", path.stem)
    if not isinstance(name, str):
        raise InputError(f"{where}: name must be a string, got {name!r}")
    extra = sorted(set(data) - {"format", "version", "mode", "name", "frames"})
    if extra:
        logger.warning("%s: ignoring unknown top-level keys %s", where, ", ".join(extra))
    frames = data.get("frames")
    if not isinstance(frames, list) or not frames:
        raise InputError(f"{where}: 'frames' must be a non-empty list")

    c2w, Ks, times = [], [], []
    for t, fr in enumerate(frames):
        at = f"{where}: frame {t}"
        if not isinstance(fr, dict):
            raise InputError(f"{at} must be an object with 'c2w'")
        unknown = sorted(set(fr) - set(_FRAME_KEYS))
        if unknown:
            raise InputError(f"{at}: unknown key {unknown[0]!r} (expected c2w, K, time)")
        if "c2w" not in fr:
            raise InputError(f"{at}: missing 'c2w'")
        c2w.append(_matrix(fr["c2w"], 4, f"{at}: c2w"))
        if "K" in fr:
            Ks.append(_matrix(fr["K"], 3, f"{at}: K"))
        if "time" in fr:
            if not _is_number(fr["time"]):
                raise InputError(f"{at}: time must be a number, got {fr['time']!r}")
            times.append(float(fr["time"]))
        for key in ("K", "time"):
            if (key in fr) != (key in frames[0]):
                raise InputError(f"{at}: '{key}' is given for some frames but not all")

    traj = Trajectory(
        c2w=np.stack(c2w),
        K=np.stack(Ks) if Ks else None,
        time=np.array(times) if times else None,
        mode=mode,
        name=name,
    )
    validate_trajectory(traj, num_frames=num_frames, where=where)
    return traj
