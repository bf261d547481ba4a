"""Keyframed camera moves: pan/tilt/roll, truck/pedestal/dolly, push-in/pull-out, orbit, zoom.

A move is an offset of the new camera from the source camera (relative mode, OpenCV axes: x right,
y down, z forward). Angles are in degrees; distances in **subject-distance units**: a translation of
0.2 is 0.2 × d0, d0 the subject depth (the robust depth of the subject in the first frame that the CLI
measures), so one preset suits any scene scale.

Moves (the sign of each is what a camera operator expects; "the image" is the new camera's image)::

    pan-left:DEG / pan-right:DEG      yaw in place; pan-left turns the camera to its left, the scene
                                      moves right in the image
    tilt-up:DEG / tilt-down:DEG       pitch in place; tilt-up looks up (−y), the scene moves down
    roll-left:DEG / roll-right:DEG    about the optical axis; roll-right tips the camera's top to its
                                      right (clockwise seen from behind), the scene turns counter-clockwise
    truck-left:D / truck-right:D      translate along x (truck-right = +x: the scene moves left)
    pedestal-up:D / pedestal-down:D   translate along y (pedestal-up = −y: the scene moves down)
    dolly-in:D / dolly-out:D, dolly:D translate along the rig's z (dolly-in = dolly:+D = +z)
    push-in:D / pull-out:D            translate along the new camera's own viewing direction (after the
                                      pan, tilt and roll), towards what it looks at
    orbit-DIR:DEG                     about the pivot (default: the subject (0, 0, d0)), DIR one of the
                                      eight arcball directions; the camera moves towards DIR on the
                                      sphere about the pivot and keeps looking at it (as ``orbit:DIR:DEG``)
    zoom:FACTOR                       focal length × FACTOR (principal point fixed)
    static                            no offset

Composition. The moves of one keyframe are joined with ``+``; they **add up per channel** (pan-left:10 +
pan-left:5 = pan-left:15, zooms multiply), so their written order does not matter, and the channels are
always composed in one fixed order, that of a camera on a rig:

    c2w = O(orbit about the pivot) · T(truck, pedestal, dolly) · R_y(pan) · R_x(tilt) · R_z(roll) · T(push ẑ)

i.e. the rig first swings about the pivot, then travels on its rails (in the orbited camera's axes,
unaffected by the head), then the head pans, then tilts about the panned x axis, then rolls; push-in
last, along the final optical axis; the zoom scales the focal length.

Keyframes give the state (the full offset from the source camera) at output frame indices; between keys
each channel is interpolated — ``spline`` (default): monotone cubic (PCHIP), C¹ so the velocity never
jumps, exact at every key and never overshooting a hold; ``linear``: piecewise linear per channel (a
one-axis rotation then is exactly SLERP); ``slerp``: pose space, geodesic rotation (SLERP) and straight
centre between the keyframe poses, focal linear. Before the first key and after the last the state holds.

CLI strings (see :mod:`gsdit.camera.presets`)::

    move:pan-left:20                      static at frame 0 → pan-left 20° at the last frame
    move:dolly-in:0.3+tilt-up:10          both channels ramp together
    move:0=static,24=pan-left:20,48=pan-left:20+dolly:0.3
    move:0=static,50%=orbit-left:20,end=orbit-left:40+zoom:1.5,linear
    move:orbit-right:30@6                 orbit about (0, 0, 6) instead of the subject

Keys are ``FRAME=MOVES`` with FRAME an output frame index, ``end`` (the last frame) or ``P%`` (rounded
P % of the way); an item ``linear``/``spline``/``slerp`` picks the interpolation. JSON (``gsdit-moves``)::

    {"format": "gsdit-moves", "version": 1, "name": "reveal", "interpolation": "spline",
     "pivot": "subject" | 6.0,
     "keyframes": [{"frame": 0, "moves": []},
                   {"frame": 24, "moves": ["pan-left:20"]},
                   {"frame": "end", "moves": ["pan-left:20", {"move": "dolly-in", "amount": 0.3}]}],
     "retime": "freeze:24"}
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.interpolate import PchipInterpolator

from gsdit.camera.intrinsics import validate_K
from gsdit.camera.retime import retime_name, retime_times
from gsdit.camera.se3 import interpolate_se3, rotation_about_axis
from gsdit.camera.trajectory import Trajectory, _check_num_frames
from gsdit.errors import InputError

__all__ = [
    "MOVES_FORMAT",
    "INTERPOLATIONS",
    "MOVE_NAMES",
    "CHANNELS",
    "Keyframe",
    "parse_moves",
    "parse_keyframes",
    "move_pose",
    "keyframed_trajectory",
    "moves_need_subject_depth",
    "is_moves_file",
    "load_moves",
]

MOVES_FORMAT = "gsdit-moves"
INTERPOLATIONS = ("spline", "linear", "slerp")
CHANNELS = ("pan", "tilt", "roll", "truck", "pedestal", "dolly", "push", "orbit_x", "orbit_y", "zoom")
"""The state of a keyframe: degrees (pan right, tilt up, roll right, orbit rotation vector), subject
distances (truck right, pedestal down, dolly in, push in) and the focal factor (zoom)."""

_DIRS = {"left": (-1.0, 0.0), "right": (1.0, 0.0), "up": (0.0, -1.0), "down": (0.0, 1.0)}
_ORBIT_DIRS = ("left", "right", "up", "down", "up-left", "up-right", "down-left", "down-right")

# name -> (channel, sign). Signs make the channel value positive for pan right / tilt up / roll right /
# truck right / pedestal down (+y) / dolly in / push in.
_MOVES: dict[str, tuple[str, float]] = {
    "pan-left": ("pan", -1.0),
    "pan-right": ("pan", 1.0),
    "tilt-up": ("tilt", 1.0),
    "tilt-down": ("tilt", -1.0),
    "roll-left": ("roll", -1.0),
    "roll-right": ("roll", 1.0),
    "truck-left": ("truck", -1.0),
    "truck-right": ("truck", 1.0),
    "pedestal-up": ("pedestal", -1.0),
    "pedestal-down": ("pedestal", 1.0),
    "dolly-in": ("dolly", 1.0),
    "dolly-out": ("dolly", -1.0),
    "dolly": ("dolly", 1.0),
    "push-in": ("push", 1.0),
    "pull-out": ("push", -1.0),
}
MOVE_NAMES = (*_MOVES, *(f"orbit-{d}" for d in _ORBIT_DIRS), "zoom", "static")
_TRANSLATIONS = ("truck", "pedestal", "dolly", "push")


@dataclass(frozen=True)
class Keyframe:
    """The state at output frame ``frame``: channel name -> value (absent channels are 0, zoom 1)."""

    frame: int
    state: tuple[float, ...]  # values in CHANNELS order


def _state(values: dict[str, float] | None = None) -> np.ndarray:
    s = np.zeros(len(CHANNELS))
    s[CHANNELS.index("zoom")] = 1.0
    for k, v in (values or {}).items():
        s[CHANNELS.index(k)] = v
    return s


def _amount(text: object, where: str) -> float:
    try:
        v = float(text)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise InputError(f"{where}: amount must be a number, got {text!r}") from None
    if isinstance(text, bool) or not math.isfinite(v):
        raise InputError(f"{where}: amount must be a finite number, got {text!r}")
    return v


def _add_move(state: np.ndarray, name: str, amount: float | None, where: str) -> None:
    """Add one move to ``state`` in place."""
    if name == "static":
        if amount is not None:
            raise InputError(f"{where}: 'static' takes no amount")
        return
    if amount is None:
        raise InputError(f"{where}: move '{name}' needs an amount, e.g. {name}:{_example(name)}")
    if name == "zoom":
        if amount <= 0:
            raise InputError(f"{where}: zoom factor must be positive, got {amount:g}")
        state[CHANNELS.index("zoom")] *= amount
    elif name.startswith("orbit-") and name[6:] in _ORBIT_DIRS:
        d = np.zeros(2)
        for part in name[6:].split("-"):
            d += _DIRS[part]
        d /= np.linalg.norm(d)
        # rotation vector θ·(d × ẑ) = θ·(d_y, −d_x, 0): the camera moves towards d about the pivot.
        state[CHANNELS.index("orbit_x")] += amount * d[1]
        state[CHANNELS.index("orbit_y")] += -amount * d[0]
    elif name in _MOVES:
        channel, sign = _MOVES[name]
        state[CHANNELS.index(channel)] += sign * amount
    else:
        raise InputError(f"{where}: unknown move '{name}'; expected one of {', '.join(MOVE_NAMES)}")


def _example(name: str) -> str:
    return "1.5" if name == "zoom" else "0.2" if _MOVES.get(name, ("",))[0] in _TRANSLATIONS else "20"


def parse_moves(text: str, where: str = "moves") -> np.ndarray:  # -> [len(CHANNELS)] state
    """The state of ``MOVE[+MOVE...]`` (each ``NAME[:AMOUNT]``, e.g. ``pan-left:20+dolly:0.3``)."""
    state = _state()
    if not isinstance(text, str) or not text.strip():
        raise InputError(f"{where}: empty move; expected e.g. pan-left:20 or static")
    for part in text.strip().split("+"):
        name, sep, amount = part.strip().partition(":")
        _add_move(state, name, _amount(amount, f"{where}: '{part.strip()}'") if sep else None, where)
    return state


def _frame_index(text: object, num_frames: int, where: str) -> int:
    last = num_frames - 1
    if isinstance(text, str):
        s = text.strip()
        if s == "end":
            return last
        if s.endswith("%"):
            p = _amount(s[:-1], f"{where}: '{s}'")
            if not 0.0 <= p <= 100.0:
                raise InputError(f"{where}: {s} must lie between 0% and 100%")
            return int(math.floor(p / 100.0 * last + 0.5))
        if not s.isdigit():
            raise InputError(f"{where}: key frame must be an index, 'end' or 'P%', got {s!r}")
        text = int(s)
    if isinstance(text, bool) or not isinstance(text, int):
        raise InputError(f"{where}: key frame must be an integer, 'end' or 'P%', got {text!r}")
    if not 0 <= text <= last:
        raise InputError(f"{where}: key frame {text} lies outside the {num_frames} output frames [0, {last}]")
    return text


def _check_keys(keys: list[Keyframe], where: str) -> list[Keyframe]:
    frames = [k.frame for k in keys]
    if not keys:
        raise InputError(f"{where}: no keyframes")
    if any(b <= a for a, b in zip(frames, frames[1:], strict=False)):
        raise InputError(f"{where}: key frames must increase strictly, got {frames}")
    return keys


def parse_keyframes(text: str, num_frames: int, where: str = "move") -> tuple[list[Keyframe], str]:
    """Keyframes and interpolation of the body of a ``move:`` string (see the module docstring).

    A body without ``=`` is one state reached at the last frame from static at frame 0.
    """
    T = _check_num_frames(num_frames)
    items = [s.strip() for s in text.split(",")]
    interp = "spline"
    if items and items[-1] in INTERPOLATIONS:
        interp = items.pop()
    if not items or not all(items):
        raise InputError(f"{where}: expected MOVES or FRAME=MOVES[,FRAME=MOVES...]")
    if len(items) == 1 and "=" not in items[0]:
        state = parse_moves(items[0], where)
        keys = [Keyframe(0, tuple(_state()))] + ([Keyframe(T - 1, tuple(state))] if T > 1 else [])
        return keys, interp
    keys = []
    for item in items:
        frame, sep, moves = item.partition("=")
        if not sep:
            raise InputError(f"{where}: '{item}' is not FRAME=MOVES (e.g. 24=pan-left:20)")
        keys.append(Keyframe(_frame_index(frame, T, where), tuple(parse_moves(moves, f"{where}: '{item}'"))))
    return _check_keys(keys, where), interp


def move_pose(state: np.ndarray, subject_depth: float, pivot_depth: float) -> np.ndarray:  # [4, 4]
    """c2w of one state: O(orbit) · T(truck, pedestal, dolly) · R_y(pan) R_x(tilt) R_z(roll) · T(push ẑ).

    Translations are × ``subject_depth``; the orbit turns about (0, 0, ``pivot_depth``).
    """
    v = dict(zip(CHANNELS, np.asarray(state, dtype=np.float64), strict=True))
    d0 = float(subject_depth)
    out = np.eye(4)
    w = np.radians([v["orbit_x"], v["orbit_y"], 0.0])
    angle = float(np.linalg.norm(w))
    if angle > 0.0:
        R = rotation_about_axis(w / angle, angle)
        p = np.array([0.0, 0.0, float(pivot_depth)])
        out[:3, :3], out[:3, 3] = R, p - R @ p
    rig = np.eye(4)
    rig[:3, 3] = d0 * np.array([v["truck"], v["pedestal"], v["dolly"]])
    head = np.eye(4)
    head[:3, :3] = (
        rotation_about_axis([0.0, 1.0, 0.0], math.radians(v["pan"]))
        @ rotation_about_axis([1.0, 0.0, 0.0], math.radians(v["tilt"]))
        @ rotation_about_axis([0.0, 0.0, 1.0], math.radians(v["roll"]))
    )
    push = np.eye(4)
    push[2, 3] = d0 * v["push"]
    return out @ rig @ head @ push


def moves_need_subject_depth(keys: list[Keyframe], pivot: float | None) -> bool:
    """True when a translation is used, or an orbit about the default (subject) pivot."""
    S = np.array([k.state for k in keys])
    idx = [CHANNELS.index(c) for c in _TRANSLATIONS]
    orbit = [CHANNELS.index("orbit_x"), CHANNELS.index("orbit_y")]
    return bool(np.any(S[:, idx] != 0.0) or (pivot is None and np.any(S[:, orbit] != 0.0)))


def _channels(keys: list[Keyframe], T: int, interp: str) -> np.ndarray:  # [T, C]
    x = np.array([k.frame for k in keys], dtype=np.float64)
    S = np.array([k.state for k in keys])
    t = np.clip(np.arange(T, dtype=np.float64), x[0], x[-1])
    if len(keys) == 1:
        return np.repeat(S, T, axis=0)
    if interp == "spline":
        out = PchipInterpolator(x, S, axis=0)(t)
    else:
        out = np.stack([np.interp(t, x, S[:, c]) for c in range(S.shape[1])], axis=1)
    for k in keys:
        out[k.frame] = k.state
    return out


def keyframed_trajectory(
    keys: list[Keyframe],
    num_frames: int,
    K: np.ndarray,  # [3, 3] source intrinsics
    subject_depth: float | None,
    interpolation: str = "spline",
    pivot: float | None = None,  # pivot depth in scene units; None: the subject (0, 0, d0)
    name: str = "move",
) -> Trajectory:
    """The relative-mode trajectory of ``keys`` over ``num_frames`` output frames.

    Exact at every key frame; see the module docstring for the composition order and interpolations.
    K is set only when a zoom is used (else None: the source K).
    """
    T = _check_num_frames(num_frames)
    if interpolation not in INTERPOLATIONS:
        raise InputError(f"{name}: interpolation {interpolation!r} is not one of {', '.join(INTERPOLATIONS)}")
    keys = _check_keys(sorted(keys, key=lambda k: k.frame), name)
    if keys[-1].frame > T - 1:
        raise InputError(f"{name}: key frame {keys[-1].frame} lies outside the {T} output frames")
    needs = moves_need_subject_depth(keys, pivot)
    if needs and subject_depth is None:
        raise InputError(
            f"{name}: needs the subject depth d0 (distances are in subject-distance units and orbits "
            "turn about the subject unless @PIVOT); use a clip with depth"
        )
    d0 = 1.0 if subject_depth is None else float(subject_depth)
    if needs and not (math.isfinite(d0) and d0 > 0):
        raise InputError(f"{name}: subject depth must be positive and finite, got {subject_depth}")
    pv = d0 if pivot is None else float(pivot)
    zi = CHANNELS.index("zoom")
    if interpolation == "slerp":
        poses = [move_pose(np.array(k.state), d0, pv) for k in keys]
        x = [k.frame for k in keys]
        c2w = np.empty((T, 4, 4))
        zoom = np.interp(np.arange(T), x, [k.state[zi] for k in keys])
        for t in range(T):
            j = min(max(int(np.searchsorted(x, t, side="right")) - 1, 0), len(x) - 1)
            if t <= x[0] or j == len(x) - 1:
                c2w[t] = poses[0] if t <= x[0] else poses[-1]
            else:
                c2w[t] = interpolate_se3(poses[j], poses[j + 1], (t - x[j]) / (x[j + 1] - x[j]))
    else:
        S = _channels(keys, T, interpolation)
        c2w = np.stack([move_pose(s, d0, pv) for s in S])
        zoom = S[:, zi]
    Ks = None
    if np.any(zoom != 1.0):
        Ks = np.repeat(validate_K(K)[None], T, axis=0)
        Ks[:, :2, :2] *= zoom[:, None, None]
    return Trajectory(c2w=c2w, K=Ks, mode="relative", name=name)


def is_moves_file(path: str | os.PathLike) -> bool:
    """True when ``path`` is a JSON file whose top-level "format" is "gsdit-moves"."""
    p = Path(path)
    if not p.is_file():
        return False
    try:
        head = p.read_text(encoding="utf-8", errors="replace")[:4096]
    except OSError:
        return False
    return f'"{MOVES_FORMAT}"' in head


_FILE_KEYS = ("format", "version", "name", "interpolation", "pivot", "keyframes", "retime")


def _read_moves_json(path: Path) -> dict:
    where = str(path)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except json.JSONDecodeError as e:
        raise InputError(f"{where} is not valid JSON (line {e.lineno}: {e.msg})") from None
    except (OSError, UnicodeDecodeError):
        raise InputError(f"{where} cannot be read as UTF-8 JSON text") from None
    if not isinstance(data, dict) or data.get("format") != MOVES_FORMAT:
        raise InputError(f'{where}: format must be "{MOVES_FORMAT}"')
    if data.get("version") != 1 or isinstance(data.get("version"), bool):
        raise InputError(f"{where}: unsupported version {data.get('version')!r} (this gsdit reads version 1)")
    extra = sorted(set(data) - set(_FILE_KEYS))
    if extra:
        raise InputError(f"{where}: unknown key {extra[0]!r} (expected {', '.join(_FILE_KEYS)})")
    return data


def load_moves(
    path: str | os.PathLike,
    num_source_frames: int,
    K: np.ndarray,  # [3, 3] source intrinsics
    subject_depth: float | None = None,
    retime: str | None = None,
) -> Trajectory:
    """Read a ``gsdit-moves`` JSON file into a trajectory for a clip of ``num_source_frames``.

    The file's ``retime`` chain, then ``retime`` (e.g. from a ``|slow:2`` suffix), set the output frame
    count and ``time``; the keyframes are output frame indices. Errors name the file and the key.
    """
    path = Path(path)
    where = str(path)
    if not path.is_file():
        raise InputError(f"trajectory file {where} not found")
    data = _read_moves_json(path)
    N = _check_num_frames(num_source_frames)
    name = data.get("name", path.stem)
    if not isinstance(name, str):
        raise InputError(f"{where}: name must be a string, got {name!r}")
    interp = data.get("interpolation", "spline")
    if interp not in INTERPOLATIONS:
        raise InputError(f"{where}: interpolation {interp!r} is not one of {', '.join(INTERPOLATIONS)}")
    pivot = data.get("pivot", "subject")
    if pivot == "subject":
        pivot = None
    elif not _is_positive_number(pivot):
        raise InputError(f'{where}: pivot must be "subject" or a positive depth, got {pivot!r}')
    chain = data.get("retime")
    if chain is not None and (not isinstance(chain, str) or not chain.strip()):
        raise InputError(f'{where}: retime must be a string such as "freeze:24", got {chain!r}')
    chain = "|".join(c for c in (chain, retime) if c)
    times = None
    if chain:
        try:
            times = retime_times(chain, N)
        except InputError as e:
            raise InputError(f"{where}: retime: {e}") from None
    T = N if times is None else len(times)
    frames = data.get("keyframes")
    if not isinstance(frames, list) or not frames:
        raise InputError(f"{where}: 'keyframes' must be a non-empty list")
    keys = []
    for i, kf in enumerate(frames):
        at = f"{where}: keyframes[{i}]"
        if not isinstance(kf, dict) or "frame" not in kf:
            raise InputError(f"{at} must be an object with 'frame' and 'moves'")
        unknown = sorted(set(kf) - {"frame", "moves"})
        if unknown:
            raise InputError(f"{at}: unknown key {unknown[0]!r} (expected frame, moves)")
        moves = kf.get("moves", [])
        if not isinstance(moves, list):
            raise InputError(f"{at}.moves must be a list of moves")
        state = _state()
        for j, mv in enumerate(moves):
            mat = f"{at}.moves[{j}]"
            if isinstance(mv, str):
                state = _combine(state, parse_moves(mv, mat))
            elif isinstance(mv, dict) and isinstance(mv.get("move"), str) and set(mv) <= {"move", "amount"}:
                amt = _amount(mv["amount"], mat) if "amount" in mv else None
                _add_move(state, mv["move"], amt, mat)
            else:
                raise InputError(f'{mat} must be a string "pan-left:20" or {{"move": ..., "amount": ...}}')
        keys.append(Keyframe(_frame_index(kf["frame"], T, f"{at}.frame"), tuple(state)))
    _check_keys(keys, f"{where}: keyframes")
    traj = keyframed_trajectory(keys, T, K, subject_depth, interp, pivot, name=f"{where}")
    if chain:
        name = f"{name}-{retime_name(chain)}"
    return Trajectory(traj.c2w, traj.K, times, "relative", name)


def _is_positive_number(v: object) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v) and v > 0


def _combine(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Channels add, zooms multiply."""
    out = a + b
    zi = CHANNELS.index("zoom")
    out[zi] = a[zi] * b[zi]
    return out
