"""Keyframed path design: viewer cameras at frames → a :class:`~gsdit.camera.Trajectory`.

A keyframe is a camera pose in the viewer's world (:mod:`gsdit.view.scene`), its focal length (a zoom of
the source K, principal point kept) and its source time. The path between keyframes is interpolated by
:func:`gsdit.camera.moves.keyframed_trajectory`, the interpolation of ``move:`` presets: each pose is
written as the state of a camera on a rig (truck/pedestal/dolly = its centre in metres, pan/tilt/roll
= its rotation R = R_y(pan) · R_x(tilt) · R_z(roll), zoom = its focal factor), and the channels are
interpolated — ``spline`` (monotone cubic), ``linear``, or ``slerp`` (geodesic between the key poses).
Angles are unwrapped from key to key, so a path never turns the long way round.

Time: a keyframe's source time defaults to its frame (the clip plays as recorded); between keyframes the
source time is linear in the output frame (two keys with one time freeze the clip, keys 2 frames per
source frame play it at half speed), before the first and after the last key it runs at speed 1 from the
nearest key, held within the clip. A path whose keys all keep their own frame as time has no ``time``.

The path has the clip's frame count. For a posed clip the keyframes live in the clip's world and the
path is a ``global`` trajectory; otherwise the world is the source camera's frame and the path is
``relative``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from gsdit.camera.moves import CHANNELS, INTERPOLATIONS, Keyframe, keyframed_trajectory, move_pose
from gsdit.camera.trajectory import Trajectory
from gsdit.errors import InputError

__all__ = ["ViewKeyframe", "PathDesign", "pose_state", "focal_zoom", "INTERPOLATIONS"]


@dataclass(frozen=True)
class ViewKeyframe:
    """A designed camera: output frame, world pose, focal factor of the source K, source time."""

    frame: int
    c2w: np.ndarray  # [4, 4] world pose (OpenCV axes)
    zoom: float = 1.0
    time: float | None = None  # source time; None: the frame itself

    def source_time(self) -> float:
        return float(self.frame if self.time is None else self.time)


def focal_zoom(K: np.ndarray | None, K_src: np.ndarray) -> float:
    """The focal factor of ``K`` over the source K (1 for None)."""
    if K is None:
        return 1.0
    K = np.asarray(K, dtype=np.float64)
    z = float(K[1, 1] / np.asarray(K_src, dtype=np.float64)[1, 1])
    if not (math.isfinite(z) and z > 0):
        raise InputError(f"keyframe K must have a positive focal length, got fy = {K[1, 1]!r}")
    return z


def _wrap_near(angle: float, ref: float | None) -> float:
    if ref is None:
        return angle
    return angle + 360.0 * round((ref - angle) / 360.0)


def pose_state(c2w: np.ndarray, zoom: float = 1.0, prev: np.ndarray | None = None) -> np.ndarray:
    """The rig state (:data:`gsdit.camera.moves.CHANNELS`) whose pose (subject depth 1) is ``c2w``;
    ``prev``: the state of the previous key, to unwrap pan and roll towards."""
    c2w = np.asarray(c2w, dtype=np.float64)
    R = c2w[:3, :3]
    tilt = math.degrees(math.asin(float(np.clip(-R[1, 2], -1.0, 1.0))))
    pan = math.degrees(math.atan2(R[0, 2], R[2, 2]))
    roll = math.degrees(math.atan2(R[1, 0], R[1, 1]))
    s = np.zeros(len(CHANNELS))
    get = (lambda c: None) if prev is None else (lambda c: float(prev[CHANNELS.index(c)]))
    values = {
        "pan": _wrap_near(pan, get("pan")),
        "tilt": tilt,
        "roll": _wrap_near(roll, get("roll")),
        "truck": c2w[0, 3],
        "pedestal": c2w[1, 3],
        "dolly": c2w[2, 3],
        "zoom": zoom,
    }
    for k, v in values.items():
        s[CHANNELS.index(k)] = v
    return s


class PathDesign:
    """The keyframes of one designed path (sorted by frame; one per frame) and their interpolation."""

    def __init__(self, num_frames: int, K_src: np.ndarray, posed: bool = False) -> None:
        self.num_frames = int(num_frames)
        self.K_src = np.asarray(K_src, dtype=np.float64)
        self.posed = posed
        self.keyframes: list[ViewKeyframe] = []
        self.interpolation = "spline"

    def __len__(self) -> int:
        return len(self.keyframes)

    def add(self, frame: int, c2w: np.ndarray, K: np.ndarray | None = None, time: float | None = None) -> int:
        """Add (or replace: one key per frame) a keyframe; returns its index."""
        frame = int(frame)
        if not 0 <= frame < self.num_frames:
            raise InputError(f"keyframe frame {frame} outside the clip's 0..{self.num_frames - 1}")
        c2w = np.asarray(c2w, dtype=np.float64)
        if c2w.shape != (4, 4) or not np.all(np.isfinite(c2w)):
            raise InputError(f"keyframe pose must be a finite 4x4 matrix, got shape {c2w.shape}")
        key = ViewKeyframe(frame, c2w.copy(), focal_zoom(K, self.K_src), self._check_time(time))
        others = [k for k in self.keyframes if k.frame != frame]
        self.keyframes = sorted([*others, key], key=lambda k: k.frame)
        return self.index_of(frame)

    def index_of(self, frame: int) -> int:
        return [k.frame for k in self.keyframes].index(frame)

    def delete(self, index: int) -> None:
        if not 0 <= index < len(self.keyframes):
            raise InputError(f"no keyframe {index} (the path has {len(self.keyframes)})")
        del self.keyframes[index]

    def _check_time(self, time: float | None) -> float | None:
        if time is None:
            return None
        t = float(time)
        if not (math.isfinite(t) and 0 <= t <= self.num_frames - 1):
            raise InputError(f"Keyframe time must lie in the clip, 0..{self.num_frames - 1}, got {time!r}")
        return t

    def set_time(self, index: int, time: float | None) -> None:
        """Set the source time of keyframe ``index`` (None: its own frame)."""
        if not 0 <= index < len(self.keyframes):
            raise InputError(f"no keyframe {index} (the path has {len(self.keyframes)})")
        self.keyframes[index] = replace(self.keyframes[index], time=self._check_time(time))

    def set_interpolation(self, name: str) -> None:
        if name not in INTERPOLATIONS:
            raise InputError(f"Interpolation must be one of {', '.join(INTERPOLATIONS)}, got {name!r}")
        self.interpolation = name

    def source_times(self) -> np.ndarray | None:  # [T] float64, or None when the clip plays as recorded
        """The source time of every output frame (module docstring)."""
        keys = self.keyframes
        if all(k.time is None or k.time == k.frame for k in keys):
            return None
        f = np.array([k.frame for k in keys], dtype=np.float64)
        s = np.array([k.source_time() for k in keys])
        t = np.arange(self.num_frames, dtype=np.float64)
        out = np.interp(t, f, s)
        out = np.where(t < f[0], s[0] + (t - f[0]), out)
        out = np.where(t > f[-1], s[-1] + (t - f[-1]), out)
        return np.clip(out, 0.0, self.num_frames - 1.0)

    def trajectory(self, name: str = "designed") -> Trajectory:
        """The designed path over the clip's frames (module docstring)."""
        if not self.keyframes:
            raise InputError("the designed path has no keyframe: add one with 'Add keyframe'")
        states: list[np.ndarray] = []
        for k in self.keyframes:
            states.append(pose_state(k.c2w, k.zoom, states[-1] if states else None))
        keys = [Keyframe(k.frame, tuple(s)) for k, s in zip(self.keyframes, states, strict=True)]
        traj = keyframed_trajectory(keys, self.num_frames, self.K_src, 1.0, self.interpolation, name=name)
        mode = "global" if self.posed else "relative"
        return Trajectory(traj.c2w, traj.K, self.source_times(), mode, name)

    def key_pose(self, index: int) -> np.ndarray:  # [4, 4] the pose the path passes through
        """The pose of keyframe ``index`` as the path renders it (rebuilt from its rig state)."""
        return move_pose(pose_state(self.keyframes[index].c2w), 1.0, 1.0)
