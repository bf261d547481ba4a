"""Diffusion as Shader's ``--camera_motion`` string (``models/pipelines.py`` ``CameraMotionGenerator``).

``trans dx dy dz [s e]; rot x|y|z deg [s e]; spiral r [s e]``, case-insensitive, operations separated by
``;`` (in a ``.txt`` file also by line breaks). Each operation ramps linearly from frame s to frame e
(default 0 and the last frame; clamped into the clip and swapped when s > e, as DaS does; s = e is refused,
DaS divides by zero there), is the identity before s and holds its final value after e; the per-frame
matrices are multiplied in order, M = M₁ · M₂ · …. DaS applies M to the first-frame (or per-frame)
camera-space points, X_new = M · X_src, so M is a world→camera delta and gsdit's relative pose is
c2w = M⁻¹. What DaS's code does (its README's list of directions disagrees with its own examples and code):
``trans``: the points move by (dx, dy, dz)·t, so +x moves the camera left, +y moves it **up**, +z moves it
**back** (zoom out); ``rot x``: the points rotate by Rx(+deg), the camera pitches down; ``rot y``: yaws left;
``rot z``: rolls. ``spiral r``: DaS's table of look-at poses (positions on a spiral of radius
r·0.1·sin(πu), looking at (0, 0, r/2)) used as the same world→camera delta, sampled at index
int(t · (T − 1)). DaS has 49 frames (0–48); here frame numbers are those of the clip (``num_frames``, 49 by
default). Translations are in scene units as written (DaS's MoGe path; its VGGT path divides them by 5).
The source K is kept.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np

from gsdit.camera.formats.base import CameraFormat, ImportContext, read_text
from gsdit.camera.formats.common import fits_head, rot4
from gsdit.camera.se3 import invert_se3, rigidity_error
from gsdit.camera.trajectory import Trajectory
from gsdit.errors import InputError

__all__ = ["FORMATS", "DAS_NUM_FRAMES", "parse_das", "das_motion", "spiral_table"]

DAS_NUM_FRAMES = 49
_KEYWORDS = ("trans", "rot", "spiral")
_SPLIT = re.compile(r"[;\n]")
_COUNTS = {"trans": (4, 6), "rot": (3, 5), "spiral": (2, 4)}
_USAGE = {
    "trans": "trans dx dy dz [start end]",
    "rot": "rot x|y|z degrees [start end]",
    "spiral": "spiral radius [start end]",
}


def spiral_table(radius: float, num_frames: int) -> np.ndarray:  # [num_frames, 4, 4]
    """DaS's ``spiral_poses``: look-at poses [R | position] along a spiral (forward/backward ratio 0.5)."""
    u = np.linspace(0.0, 1.0, num_frames)
    r = np.sin(np.pi * u) * radius * 0.1
    th = 2.0 * np.pi * u
    z = -r * 0.5  # their z[z<0] *= 0.5 and z[z>0] *= 0.5
    pos = np.stack([r * np.sin(th), r * np.cos(th) * 0.3, z], axis=1)
    target = np.array([0.0, 0.0, radius * 0.5])
    out = np.tile(np.eye(4), (num_frames, 1, 1))
    up = np.array([0.0, 1.0, 0.0])
    with np.errstate(invalid="ignore", divide="ignore"):
        for i, p in enumerate(pos):
            d = (target - p) / np.linalg.norm(target - p)
            right = np.cross(up, d)
            right /= np.linalg.norm(right)
            out[i, :3, :3] = np.stack([right, np.cross(d, right), d], axis=1)  # inv of rows = columns
            out[i, :3, 3] = p
    return out


def _frame(text: str, where: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise InputError(f"{where}: start and end must be integer frame numbers, got {text!r}") from None


def _number(text: str, where: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise InputError(f"{where}: expected a number, got {text!r}") from None
    if not math.isfinite(v):
        raise InputError(f"{where}: values must be finite, got {text!r}")
    return v


def _ramp(n: int, s: int, e: int) -> np.ndarray:  # [n] progress t of each frame, held after e
    f = np.arange(n)
    return np.clip((f - s) / (e - s), 0.0, 1.0)


def das_motion(text: str, num_frames: int = DAS_NUM_FRAMES, where: str = "DaS camera motion") -> np.ndarray:
    """The per-frame world→camera deltas M [num_frames, 4, 4] of a DaS motion string; one-line errors."""
    if isinstance(num_frames, bool) or not isinstance(num_frames, int | np.integer) or num_frames < 2:
        raise InputError(f"{where}: needs at least 2 frames, got {num_frames!r}")
    n, last = int(num_frames), int(num_frames) - 1
    M = np.tile(np.eye(4), (n, 1, 1))
    segments = [s.strip() for s in _SPLIT.split(text) if s.strip()]
    if not segments:
        raise InputError(f"{where}: no operations (expected e.g. 'trans 0 0 -0.5; rot y 20')")
    for seg in segments:
        at = f"{where}: {seg!r}"
        p = seg.lower().split()
        kind = p[0]
        if kind not in _KEYWORDS:
            raise InputError(f"{at}: unknown operation {kind!r} (expected trans, rot or spiral)")
        if len(p) not in _COUNTS[kind]:
            raise InputError(f"{at}: expected '{_USAGE[kind]}'")
        s, e = 0, last
        if len(p) == _COUNTS[kind][1]:
            s, e = (min(max(_frame(v, at), 0), last) for v in p[-2:])
            s, e = min(s, e), max(s, e)
            if s == e:
                raise InputError(f"{at}: start and end frame must differ (both {s} within 0..{last})")
        t = _ramp(n, s, e)
        cur = np.tile(np.eye(4), (n, 1, 1))
        if kind == "trans":
            d = np.array([_number(v, at) for v in p[1:4]])
            cur[:, :3, 3] = t[:, None] * d
        elif kind == "rot":
            if p[1] not in ("x", "y", "z"):
                raise InputError(f"{at}: rotation axis must be x, y or z, got {p[1]!r}")
            deg = _number(p[2], at)
            cur = np.stack([rot4(p[1], deg * ti) for ti in t])
        else:
            table = spiral_table(_number(p[1], at), n)
            idx = [int(((f - s) / (e - s)) * (n - 1)) for f in range(s, e + 1)]
            cur[s : e + 1] = table[idx]
            cur[e + 1 :] = table[idx[-1]]
            if not np.all(np.isfinite(cur)):
                raise InputError(f"{at}: the spiral radius must be non-zero")
        M = M @ cur
    for f in range(n):
        if max(rigidity_error(M[f])) > 1e-6:
            raise InputError(f"{where}: frame {f}: the motion is not a rigid transform")
    return M


def parse_das(text: str, num_frames: int = DAS_NUM_FRAMES, name: str = "das") -> Trajectory:
    """A DaS motion string as a relative gsdit trajectory (c2w = M⁻¹), for the ``das:"..."`` preset."""
    return Trajectory(invert_se3(das_motion(text, num_frames)), None, None, "relative", name)


def _detect(path: Path, head: str) -> bool:
    if path.suffix.lower() != ".txt" or not fits_head(path):
        return False
    segments = [s.split() for s in _SPLIT.split(head) if s.strip()]
    return bool(segments) and all(s[0].lower() in _KEYWORDS for s in segments)


def _read(path: Path, ctx: ImportContext) -> list[Trajectory]:
    n = DAS_NUM_FRAMES if ctx.num_frames is None else ctx.num_frames
    M = das_motion(read_text(path), n, where=str(path))
    return [Trajectory(invert_se3(M), None, None, "relative", path.stem)]


FORMATS = [
    CameraFormat(
        name="das",
        description="Diffusion as Shader camera motion in a .txt ('trans dx dy dz [s e]; rot y 20')",
        suffixes=(".txt",),
        detect=_detect,
        read=_read,
    )
]
