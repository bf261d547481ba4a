"""Named camera trajectories (DESIGN.md "Camera presets") and the parser of their CLI strings.

All presets are relative-mode trajectories: offsets from the source camera at the same time, in OpenCV
source-camera coordinates (x right, y down, z forward). Let u(t) = t/(T−1) ∈ [0, 1] (u = 0 for T = 1).

- ``arcball:DIR[:DEG][@PIVOT]`` — the GS-DiT evaluation protocol. The camera orbits the pivot p = (0, 0, 2):
  c2w(θ) = T(p) · R(θ) · T(−p), R the rotation by θ about a = d × ẑ, d the unit image-plane direction
  (left = (−1,0,0), up = (0,−1,0), up-left = (−1,−1,0)/√2, ...). Since R(θ)(−2ẑ) = 2(sin θ·d − cos θ·ẑ),
  the centre p + R(θ)(−p) moves towards d on the sphere of radius 2 about p and the optical axis R ẑ
  passes through p. θ(t) = DEG·(1 − |2u − 1|): 0 at the first frame, DEG at the middle frame (for an
  even T the two middle frames straddle the peak at DEG·(1 − 1/(T−1))), 0 again at the last frame.
  ``@PIVOT`` moves the pivot to (0, 0, PIVOT) (a depth in scene units, ``@6``) or to the subject,
  (0, 0, d0) with ``@subject`` (d0 = the robust depth of the subject in the first frame, which the CLI
  measures; without depth ``@subject`` is refused). Without ``@`` the pivot is the paper's (0, 0, 2).
  ``arcball:all[:DEG][@PIVOT]`` stands for the eight directions (:func:`expand_spec`).
- ``orbit:DIR:DEG[@PIVOT]`` — the same geometry with a monotone θ(t) = DEG·u (``orbit:all:DEG`` too).
- ``dolly-zoom:FRACTION`` — the camera moves along its optical axis by Δ = FRACTION·d0·u (towards the
  subject for FRACTION > 0) while f(t) = f0·(d0 − Δ)/d0: a point (x, y, d0) projects to
  f(t)·x/(d0 − Δ) + cx = f0·x/d0 + cx, so the subject plane z = d0 keeps its image exactly.
- ``zoom:FACTOR`` — static camera, f(t) = f0·(1 + (FACTOR − 1)·u), principal point fixed.
- ``static`` — the identity everywhere (reproduces the input view).
- ``move:...[@PIVOT]`` — keyframed camera moves (:mod:`gsdit.camera.moves`): pan/tilt/roll in degrees,
  truck/pedestal/dolly/push-in in subject-distance units (× d0), orbit about the subject (or PIVOT),
  zoom. Examples::

      move:pan-left:20                         static → pan-left 20° at the last frame
      move:dolly-in:0.3+tilt-up:10             two channels at once (channels add; fixed rig order)
      move:0=static,24=pan-left:20,48=pan-left:20+dolly:0.3
      move:0=static,50%=orbit-left:20,end=orbit-left:40+zoom:1.5,linear
      move:orbit-right:30@6                    orbit about (0, 0, 6) rather than the subject

- a path to a trajectory.json (``gsdit-trajectory``: loaded and validated against the clip length) or to
  a keyframed ``gsdit-moves`` JSON (:func:`gsdit.camera.moves.load_moves`).

Any of these takes re-timing suffixes after ``|`` (:mod:`gsdit.camera.retime`; quote in a shell):
``'arcball:left|freeze:24'`` (bullet time), ``'orbit:left:30|slow:2'`` ((N−1)·2+1 frames at half
speed), ``'static|reverse'``; they apply left to right. In full a string reads::

    CAMERA[@PIVOT][|RETIME]...        e.g.  'arcball:left:20@subject|freeze:24'
                                            'move:0=static,end=orbit-left:30+zoom:1.3@6|slow:2|reverse'
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from gsdit.camera.intrinsics import default_K, validate_K
from gsdit.camera.moves import is_moves_file, keyframed_trajectory, load_moves, parse_keyframes
from gsdit.camera.retime import apply_retime, retime_name, retime_times, split_retime
from gsdit.camera.se3 import rotation_about_axis
from gsdit.camera.trajectory import Trajectory, _check_num_frames, load_trajectory
from gsdit.errors import InputError

__all__ = [
    "ARCBALL_DIRECTIONS",
    "ARCBALL_PIVOT",
    "PRESET_SPECS",
    "direction_vector",
    "arcball",
    "orbit",
    "dolly_zoom",
    "zoom",
    "static",
    "make_trajectory",
    "expand_spec",
    "needs_subject_depth",
]

ARCBALL_DIRECTIONS = ("left", "right", "up", "down", "up-left", "up-right", "down-left", "down-right")
"""The eight image-plane directions of the arcball protocol, in the paper's order."""

ARCBALL_PIVOT = (0.0, 0.0, 2.0)
"""The arcball pivot in source-camera coordinates (metres, on the optical axis)."""

PRESET_SPECS = (
    "arcball:DIR[:DEG][@PIVOT]",
    "orbit:DIR:DEG[@PIVOT]",
    "move:MOVES|FRAME=MOVES,...[@PIVOT]",
    "dolly-zoom:FRACTION",
    "zoom:FACTOR",
    "static",
)

_IMAGE_DIRECTIONS = {"left": (-1.0, 0.0), "right": (1.0, 0.0), "up": (0.0, -1.0), "down": (0.0, 1.0)}


def direction_vector(direction: str) -> np.ndarray:  # [3]
    """Unit image-plane direction d of a direction name (left = −x, up = −y; diagonals normalised)."""
    if direction not in ARCBALL_DIRECTIONS:
        raise InputError(f"arcball direction {direction!r} is not one of {', '.join(ARCBALL_DIRECTIONS)}")
    d = np.zeros(3)
    for part in direction.split("-"):
        d[:2] += _IMAGE_DIRECTIONS[part]
    return d / np.linalg.norm(d)


def _progress(num_frames: int) -> np.ndarray:  # [T] u(t) = t / (T − 1)
    T = _check_num_frames(num_frames)
    return np.arange(T) / (T - 1) if T > 1 else np.zeros(1)


def _orbit_poses(direction: str, thetas_rad: np.ndarray, pivot: tuple[float, float, float]) -> np.ndarray:
    """c2w(θ) = T(p) · R(θ) · T(−p), R about a = d × ẑ (the camera moves towards d)."""
    d = direction_vector(direction)
    p = np.asarray(pivot, dtype=np.float64).reshape(3)
    if not np.all(np.isfinite(p)):
        raise InputError(f"pivot must be finite, got {p.tolist()}")
    axis = np.cross(d, [0.0, 0.0, 1.0])
    out = np.repeat(np.eye(4)[None], len(thetas_rad), axis=0)
    for t, theta in enumerate(thetas_rad):
        R = rotation_about_axis(axis, float(theta))
        out[t, :3, :3] = R
        out[t, :3, 3] = p - R @ p
    return out


def _check_finite(value: float, what: str) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{what} must be a number, got {value!r}") from None
    if not math.isfinite(v):
        raise InputError(f"{what} must be finite, got {value}")
    return v


def arcball(
    direction: str,
    num_frames: int,
    degrees: float = 30.0,
    pivot: tuple[float, float, float] = ARCBALL_PIVOT,
) -> Trajectory:
    """The paper's arcball: out to ``degrees`` about ``pivot`` towards ``direction`` at the middle, and back.

    θ(t) = DEG·(1 − |2t − (T−1)| / (T−1)) in exact integer steps (0 at both ends, DEG at the middle frame
    of an odd T). The optical axis passes through the pivot when the pivot is on the source axis (0,0,z).
    """
    deg = _check_finite(degrees, "arcball angle")
    T = _check_num_frames(num_frames)
    t = np.arange(T)
    shape = 1.0 - np.abs(2 * t - (T - 1)) / (T - 1) if T > 1 else np.zeros(1)
    c2w = _orbit_poses(direction, np.radians(deg * shape), pivot)
    return Trajectory(c2w=c2w, mode="relative", name=f"arcball-{direction}-{deg:g}")


def orbit(
    direction: str,
    num_frames: int,
    degrees: float,
    pivot: tuple[float, float, float] = ARCBALL_PIVOT,
) -> Trajectory:
    """Arcball geometry with a monotone angle θ(t) = DEG·t/(T−1): from the source view to DEG at the end."""
    deg = _check_finite(degrees, "orbit angle")
    c2w = _orbit_poses(direction, np.radians(deg * _progress(num_frames)), pivot)
    return Trajectory(c2w=c2w, mode="relative", name=f"orbit-{direction}-{deg:g}")


def _scale_focal(K: np.ndarray, s: np.ndarray) -> np.ndarray:  # K: [3,3], s: [T] -> [T,3,3]
    """Scale the focal block [[fx, skew], [0, fy]] by s(t); the principal point stays put."""
    out = np.repeat(K[None], len(s), axis=0)
    out[:, :2, :2] *= s[:, None, None]
    return out


def dolly_zoom(
    fraction: float,
    num_frames: int,
    K: np.ndarray,  # [3, 3] source intrinsics
    subject_depth: float | None,
) -> Trajectory:
    """Dolly zoom: travel Δ(t) = FRACTION·d0·t/(T−1) along the optical axis with f(t) = f0·(d0 − Δ)/d0.

    The plane at depth d0 = ``subject_depth`` (e.g. the median depth of the central region) keeps its
    image size exactly; nearer and farther content changes size in opposite senses (the "vertigo" effect).
    FRACTION < 1 (1 would put the camera on the subject plane); negative values move away.
    """
    fr = _check_finite(fraction, "dolly-zoom fraction")
    if fr >= 1.0:
        raise InputError(
            f"dolly-zoom fraction must be < 1 (1 puts the camera on the subject), got {fraction}"
        )
    if subject_depth is None:
        raise InputError(
            "dolly-zoom needs the subject depth d0 (e.g. the median depth of the central region)"
        )
    d0 = _check_finite(subject_depth, "dolly-zoom subject depth")
    if d0 <= 0:
        raise InputError(f"dolly-zoom subject depth must be positive, got {subject_depth}")
    K = validate_K(K)
    delta = fr * d0 * _progress(num_frames)  # Δ(t)
    c2w = np.repeat(np.eye(4)[None], len(delta), axis=0)
    c2w[:, 2, 3] = delta
    return Trajectory(
        c2w=c2w, K=_scale_focal(K, (d0 - delta) / d0), mode="relative", name=f"dolly-zoom-{fr:g}"
    )


def zoom(
    factor: float,
    num_frames: int,
    K: np.ndarray,  # [3, 3] source intrinsics
) -> Trajectory:
    """Static camera whose focal length goes linearly from f0 to FACTOR·f0: f(t) = f0·(1 + (FACTOR−1)·u)."""
    fa = _check_finite(factor, "zoom factor")
    if fa <= 0:
        raise InputError(f"zoom factor must be positive, got {factor}")
    K = validate_K(K)
    s = 1.0 + (fa - 1.0) * _progress(num_frames)
    c2w = np.repeat(np.eye(4)[None], len(s), axis=0)
    return Trajectory(c2w=c2w, K=_scale_focal(K, s), mode="relative", name=f"zoom-{fa:g}")


def static(num_frames: int) -> Trajectory:
    """The identity at every frame: the source camera itself."""
    T = _check_num_frames(num_frames)
    return Trajectory(c2w=np.repeat(np.eye(4)[None], T, axis=0), mode="relative", name="static")


def _number(text: str, spec: str, what: str) -> float:
    return _check_finite(text, f"camera preset '{spec}': {what}")


_PIVOTED = ("arcball", "orbit", "move")
_PRESET_NAMES = ("arcball", "orbit", "move", "dolly-zoom", "zoom", "static")


def _split_pivot(camera: str) -> tuple[str, str | None]:
    """``'arcball:left@6'`` -> ``('arcball:left', '6')`` for preset names (not for file paths)."""
    if camera.split(":", 1)[0] in _PRESET_NAMES and "@" in camera:
        base, _, pivot = camera.rpartition("@")
        return base, pivot.strip()
    return camera, None


def _pivot_depth(text: str | None, spec: str, subject_depth: float | None) -> float | None:
    """The pivot depth of ``@PIVOT``: a positive number, or the subject depth for ``subject``."""
    if text is None:
        return None
    if text == "subject":
        if subject_depth is None:
            raise InputError(
                f"camera preset '{spec}': @subject needs the subject depth (a clip with depth); "
                "give the pivot depth instead, e.g. @6"
            )
        d = _check_finite(subject_depth, f"camera preset '{spec}': subject depth")
    else:
        d = _number(text, spec, "pivot depth @PIVOT (a depth in scene units, or subject)")
    if d <= 0:
        raise InputError(f"camera preset '{spec}': the pivot depth must be positive, got {d:g}")
    return d


def _move_label(body: str, num_keys: int) -> str:
    """A short name: ``move-pan-left20_dolly0.3``, or ``move-3keys-<last key>`` for keyframes."""
    items = [i for i in body.split(",") if "=" in i or ":" in i or i.strip() == "static"]
    last = items[-1].partition("=")[2] if "=" in items[-1] else items[-1]
    text = last.replace(":", "").replace("+", "_").strip()
    text = "".join(c for c in text if c.isalnum() or c in "-._")[:48]
    return f"move-{num_keys}keys-{text}" if "=" in body else f"move-{text}"


def expand_spec(spec: str) -> list[str]:
    """The camera strings one ``--trajectory`` stands for: ``arcball:all[:DEG][@PIVOT][|...]`` (and
    ``orbit:all:DEG...``) give the eight directions in the paper's order; anything else gives itself.

    >>> expand_spec("arcball:all:20@subject")[:2]
    ['arcball:left:20@subject', 'arcball:right:20@subject']
    >>> expand_spec("zoom:2")
    ['zoom:2']
    """
    if not isinstance(spec, str):
        return [spec]
    camera, retime = split_retime(spec.strip())
    base, pivot = _split_pivot(camera)
    name, *args = base.split(":")
    if name not in ("arcball", "orbit") or not args or args[0] != "all":
        return [spec]
    tail = (":" + ":".join(args[1:]) if len(args) > 1 else "") + (f"@{pivot}" if pivot is not None else "")
    tail += f"|{retime}" if retime is not None else ""
    return [f"{name}:{d}{tail}" for d in ARCBALL_DIRECTIONS]


def needs_subject_depth(spec: str) -> bool:
    """Whether ``spec`` may use the subject depth d0 (the CLI then measures it from the clip's depth):
    dolly-zoom, ``@subject``, keyframed moves (strings and gsdit-moves files)."""
    if not isinstance(spec, str):
        return False
    camera, _ = split_retime(spec.strip())
    base, pivot = _split_pivot(camera)
    name = base.split(":", 1)[0]
    return name in ("dolly-zoom", "move") or pivot == "subject" or is_moves_file(base)


def make_trajectory(
    spec: str,
    num_frames: int,
    K: np.ndarray | None,  # [3, 3] source intrinsics (None: default_K(width, height))
    width: int,
    height: int,
    subject_depth: float | None = None,
) -> Trajectory:
    """Build the trajectory of a CLI camera string (see the module docstring) for a ``num_frames`` clip.

    Presets give relative-mode trajectories; a trajectory.json path gives what the file holds (validated
    against ``num_frames``; a global-mode file needs the clip's poses, see
    :meth:`Trajectory.camera_from_source`). ``subject_depth`` is d0 of the dolly zoom, of ``@subject``
    and of the keyframed moves' distance unit. A ``|`` re-timing suffix sets ``time`` (and, for slow
    motion, the frame count: presets are built for the new count). ``arcball:all`` is refused: expand
    it first with :func:`expand_spec`.

    The arcball of the paper turns 30° about the pivot (0, 0, 2) by the middle frame and comes back:

    >>> t = make_trajectory("arcball:left", 5, None, 64, 48)
    >>> t.name, t.mode, len(t)
    ('arcball-left-30', 'relative', 5)
    >>> np.degrees(np.arccos(t.c2w[2][0, 0])).round(1), t.c2w[4].round(6).tolist() == np.eye(4).tolist()
    (np.float64(30.0), True)
    >>> make_trajectory("zoom:2", 3, None, 64, 48).K[:, 0, 0] / default_K(64, 48)[0, 0]
    array([1. , 1.5, 2. ])
    >>> make_trajectory("static|slow:2", 3, None, 64, 48).time
    array([0. , 0.5, 1. , 1.5, 2. ])
    """
    if not isinstance(spec, str) or not spec.strip():
        raise InputError(f"camera preset must be a non-empty string, got {spec!r}")
    spec = spec.strip()
    K = default_K(width, height) if K is None else validate_K(K, where="K", width=width, height=height)
    camera, retime = split_retime(spec)
    if not camera:
        raise InputError(f"camera preset '{spec}': no camera before '|' (e.g. 'arcball:left|freeze:24')")
    base, pivot_text = _split_pivot(camera)
    times = None
    if retime is not None:
        try:
            times = retime_times(retime, _check_num_frames(num_frames))
        except InputError as e:
            raise InputError(f"camera preset '{spec}': {e}") from None
    known = base.split(":", 1)[0] in _PRESET_NAMES
    if base.lower().endswith(".json") or (not known and Path(base).is_file()):
        if is_moves_file(base):
            return load_moves(base, num_frames, K, subject_depth, retime=retime)
        traj = load_trajectory(base, num_frames=num_frames)
        try:  # the file's own frames (and times, if it re-times already) are re-timed
            return apply_retime(traj, retime, num_frames)
        except InputError as e:
            raise InputError(f"camera preset '{spec}': {e}") from None
    traj = _preset(spec, base, pivot_text, num_frames if times is None else len(times), K, subject_depth)
    if times is None:
        return traj
    return Trajectory(traj.c2w, traj.K, times, traj.mode, f"{traj.name}-{retime_name(retime)}")


def _preset(
    spec: str, base: str, pivot_text: str | None, num_frames: int, K: np.ndarray, subject_depth: float | None
) -> Trajectory:
    """The camera of a preset string without its re-timing suffix (``base``, ``@PIVOT`` split off)."""
    name, *args = base.split(":", 1 if base.startswith("move:") else -1)

    def expect(lo: int, hi: int, usage: str) -> None:
        if not lo <= len(args) <= hi:
            raise InputError(f"camera preset '{spec}': expected {usage}")

    if pivot_text is not None and name not in _PIVOTED:
        raise InputError(f"camera preset '{spec}': only arcball, orbit and move take @PIVOT")
    pivot = _pivot_depth(pivot_text, spec, subject_depth)
    at = "" if pivot is None else "-pivot-subject" if pivot_text == "subject" else f"-pivot{pivot:g}"
    if name in ("arcball", "orbit") and args and args[0] == "all":
        raise InputError(
            f"camera preset '{spec}': '{name}:all' stands for 8 cameras; expand it with "
            "gsdit.camera.expand_spec (the CLI does) or name one direction"
        )
    if name == "arcball":
        expect(1, 2, "arcball:DIR[:DEG][@PIVOT] with DIR one of all, " + ", ".join(ARCBALL_DIRECTIONS))
        deg = _number(args[1], spec, "angle DEG") if len(args) == 2 else 30.0
        traj = arcball(args[0], num_frames, deg, ARCBALL_PIVOT if pivot is None else (0.0, 0.0, pivot))
        return Trajectory(traj.c2w, mode="relative", name=traj.name + at)
    if name == "orbit":
        expect(2, 2, "orbit:DIR:DEG[@PIVOT] with DIR one of all, " + ", ".join(ARCBALL_DIRECTIONS))
        deg = _number(args[1], spec, "angle DEG")
        traj = orbit(args[0], num_frames, deg, ARCBALL_PIVOT if pivot is None else (0.0, 0.0, pivot))
        return Trajectory(traj.c2w, mode="relative", name=traj.name + at)
    if name == "move":
        expect(1, 1, "move:MOVES or move:FRAME=MOVES,FRAME=MOVES[,linear|spline|slerp][@PIVOT]")
        where = f"camera preset '{spec}'"
        keys, interp = parse_keyframes(args[0], num_frames, where)
        label = _move_label(args[0], len(keys))
        return keyframed_trajectory(keys, num_frames, K, subject_depth, interp, pivot, name=label + at)
    if name == "dolly-zoom":
        expect(1, 1, "dolly-zoom:FRACTION")
        return dolly_zoom(_number(args[0], spec, "FRACTION"), num_frames, K, subject_depth)
    if name == "zoom":
        expect(1, 1, "zoom:FACTOR")
        return zoom(_number(args[0], spec, "FACTOR"), num_frames, K)
    if name == "static":
        expect(0, 0, "static (no arguments)")
        return static(num_frames)
    raise InputError(
        f"unknown camera preset '{spec}'; expected one of {', '.join(PRESET_SPECS)} "
        "or a path to a trajectory.json"
    )
