"""Re-timing: which source time each output frame shows (``Trajectory.time``), composable with any camera.

A camera string takes re-timing suffixes after ``|`` (quote the string in a shell)::

    'arcball:left|freeze:24'     bullet time: every output frame shows source frame 24 while the camera
                                 moves (same frame count as the clip)
    'orbit:left:30|slow:2'       slow motion: the whole clip plays 2× slower, so the output has
                                 (N − 1)·2 + 1 frames (97 for 49) at source times 0, 0.5, 1, ...; the
                                 camera path is spread over all of them. slow:0.5 plays twice as fast.
    'static|reverse'             the clip backwards: source time N − 1 − t (the camera path is not
                                 reversed: it still runs from its first to its last frame)
    'move:pan-left:20|slow:2|reverse'   suffixes apply left to right

Freeze times may be fractional (the source is then interpolated between frames, like slow motion).
Only the time changes: a camera path given as a file is resampled over its progress when a suffix
changes the frame count (slow), and presets are built for the new count directly.
"""

from __future__ import annotations

import math

import numpy as np

from gsdit.camera.trajectory import Trajectory
from gsdit.errors import InputError

__all__ = [
    "RETIME_SPECS",
    "split_retime",
    "parse_retime",
    "retime_times",
    "retime_freeze",
    "retime_slow",
    "retime_reverse",
    "apply_retime",
    "retime_name",
    "describe_retime",
]

RETIME_SPECS = ("freeze:T", "slow:FACTOR", "reverse")


def split_retime(spec: str) -> tuple[str, str | None]:
    """``'arcball:left|freeze:24'`` -> ``('arcball:left', 'freeze:24')``; no ``|`` -> (spec, None)."""
    camera, sep, retime = spec.partition("|")
    return camera.strip(), (retime.strip() if sep else None)


def _number(text: str, what: str, spec: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise InputError(f"re-timing '{spec}': {what} must be a number, got {text!r}") from None
    if not math.isfinite(v):
        raise InputError(f"re-timing '{spec}': {what} must be finite, got {text}")
    return v


def parse_retime(text: str) -> list[tuple[str, float | None]]:
    """``'slow:2|reverse'`` -> ``[('slow', 2.0), ('reverse', None)]`` (one-line errors naming the part)."""
    ops: list[tuple[str, float | None]] = []
    for part in [p.strip() for p in text.split("|")]:
        name, sep, arg = part.partition(":")
        if name == "freeze" and sep:
            ops.append(("freeze", _number(arg, "source time T", part)))
        elif name == "slow" and sep:
            f = _number(arg, "FACTOR", part)
            if f <= 0:
                raise InputError(f"re-timing '{part}': FACTOR must be positive, got {arg}")
            ops.append(("slow", f))
        elif name == "reverse" and not sep:
            ops.append(("reverse", None))
        else:
            raise InputError(f"unknown re-timing '{part}'; expected one of {', '.join(RETIME_SPECS)}")
    return ops


def _slow_count(n: int, factor: float) -> int:
    """Output frames of slow motion by ``factor`` over n frames: ⌊(n − 1)·factor⌋ + 1 (1e-9 slack)."""
    return int(math.floor((n - 1) * factor + 1e-9)) + 1


def _apply(times: np.ndarray, op: str, value: float | None, num_source_frames: int | None) -> np.ndarray:
    if op == "freeze":
        if num_source_frames is not None and not 0.0 <= value <= num_source_frames - 1:
            raise InputError(
                f"re-timing 'freeze:{value:g}': T must lie within the clip [0, {num_source_frames - 1}]"
            )
        return np.full(len(times), float(value))
    if op == "slow":
        j = np.arange(_slow_count(len(times), value), dtype=np.float64) / value
        return np.interp(j, np.arange(len(times), dtype=np.float64), times)
    return times[::-1].copy()


def retime_times(text: str, num_source_frames: int) -> np.ndarray:  # [M] source time per output frame
    """The source times of a re-timing chain applied to a clip of ``num_source_frames`` (times 0..N−1)."""
    times = np.arange(num_source_frames, dtype=np.float64)
    for op, value in parse_retime(text):
        times = _apply(times, op, value, num_source_frames)
    return times


def _with_times(traj: Trajectory, times: np.ndarray, suffix: str) -> Trajectory:
    base = traj if len(times) == len(traj) else traj.resample(len(times))
    return Trajectory(base.c2w, base.K, times, traj.mode, f"{traj.name}-{suffix}")


def retime_freeze(traj: Trajectory, t: float, num_source_frames: int | None = None) -> Trajectory:
    """Bullet time: every frame shows source time ``t``; the camera path is unchanged."""
    t = _number(str(t), "source time T", f"freeze:{t}")
    return _with_times(traj, _apply(traj.source_times(), "freeze", t, num_source_frames), f"freeze-{t:g}")


def retime_slow(traj: Trajectory, factor: float) -> Trajectory:
    """Slow motion by ``factor``: ⌊(T − 1)·factor⌋ + 1 frames at source times s(j / factor).

    s is the trajectory's own source time (linear between frames); the camera path is resampled over
    the new frame count (:meth:`Trajectory.resample`). ``factor`` < 1 speeds the clip up.
    """
    f = _number(str(factor), "FACTOR", f"slow:{factor}")
    if f <= 0:
        raise InputError(f"re-timing 'slow:{factor}': FACTOR must be positive")
    return _with_times(traj, _apply(traj.source_times(), "slow", f, None), f"slow-{f:g}")


def retime_reverse(traj: Trajectory) -> Trajectory:
    """The source times backwards (s[T − 1 − t]); the camera path is unchanged."""
    return _with_times(traj, _apply(traj.source_times(), "reverse", None, None), "reverse")


def apply_retime(traj: Trajectory, text: str | None, num_source_frames: int | None = None) -> Trajectory:
    """``traj`` re-timed by a chain such as ``'slow:2|reverse'`` (None: unchanged)."""
    if text is None:
        return traj
    for op, value in parse_retime(text):
        if op == "freeze":
            traj = retime_freeze(traj, value, num_source_frames)
        elif op == "slow":
            traj = retime_slow(traj, value)
        else:
            traj = retime_reverse(traj)
    return traj


def retime_name(text: str) -> str:
    """The name suffix of a chain: ``'freeze:24|reverse'`` -> ``'freeze-24-reverse'``."""
    return "-".join(op if v is None else f"{op}-{v:g}" for op, v in parse_retime(text))


def describe_retime(time: np.ndarray | None) -> str:
    """The kind of re-timing of a time array, in words: none, freeze (bullet time) at T, slow motion ×F,
    fast ×F, reverse (and combinations such as "reverse, slow motion ×2"), or custom."""
    if time is None:
        return "none"
    s = np.asarray(time, dtype=np.float64)
    if len(s) < 2:
        return f"single frame at source time {s[0]:g}"
    if np.ptp(s) == 0.0:
        return f"freeze (bullet time) at source time {s[0]:g}"
    d = np.diff(s)
    if not np.allclose(d, d[0], rtol=1e-9, atol=1e-12):
        return "custom"
    speed = abs(float(d[0]))
    parts = ["reverse"] if d[0] < 0 else []
    if not math.isclose(speed, 1.0, rel_tol=1e-9):
        parts.append(f"slow motion ×{1 / speed:.4g}" if speed < 1 else f"fast ×{speed:.4g}")
    return ", ".join(parts) or "none"
