"""The interface every camera-path format implements: a reader, optionally a writer, and a detector.

Readers return gsdit :class:`~gsdit.camera.trajectory.Trajectory` objects: OpenCV-axis (x right, y down,
z forward) 4×4 float64 camera-to-world poses in metres, per-frame K in pixels of the clip (or None: keep
the source K), optional per-frame source ``time``. A format that stores absolute poses in a world of its
own gives ``mode="global"`` with the poses **as stored** (converted to OpenCV axes and metres only);
:func:`anchor_to_first` (applied by ``gsdit render`` for an unposed clip) makes them offsets from the
first camera. A format defined relative to the source camera (TrajectoryCrafter, ViewCrafter, DaS, NeoVerse
relative) gives ``mode="relative"``.

Every error is an :class:`~gsdit.errors.InputError` of one line naming the file and the line or key.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gsdit.camera.se3 import invert_se3
from gsdit.camera.trajectory import Trajectory
from gsdit.errors import InputError

__all__ = ["ImportContext", "ExportContext", "CameraFormat", "anchor_to_first", "read_text", "HEAD_BYTES"]

HEAD_BYTES = 4096
"""How much of a file the detectors see."""


@dataclass(frozen=True)
class ImportContext:
    """What a reader may need from the clip the path will drive (all optional)."""

    num_frames: int | None = None  # the clip's length: formats without a frame count are resampled to it
    width: int | None = None  # the clip's size, for intrinsics stored normalised or for another size
    height: int | None = None
    K: np.ndarray | None = None  # [3, 3] the clip's K (formats without intrinsics keep it)
    subject_depth: float | None = None  # metres: depth at the centre pixel (TrajectoryCrafter's radius)
    camera: str | None = None  # one camera of a multi-camera file (ReCamMaster "cam03"); None: all


@dataclass(frozen=True)
class ExportContext:
    """What a writer may need beyond the trajectory."""

    width: int  # image size the K refers to
    height: int
    K: np.ndarray | None = None  # [3, 3] the source K, for trajectories that keep it (traj.K is None)
    fps: float = 24.0


@dataclass(frozen=True)
class CameraFormat:
    """One format: ``name`` is what ``--from``/``--to`` take."""

    name: str
    description: str  # one line: the tool and file it is
    suffixes: tuple[str, ...]  # file suffixes it uses ('.json', '.txt', '.npz'); () for strings
    detect: Callable[[Path, str], bool]  # (path, its first HEAD_BYTES as text) -> is it this format
    read: Callable[[Path, ImportContext], list[Trajectory]]
    write: Callable[[Trajectory, Path, ExportContext], None] | None = None


def anchor_to_first(traj: Trajectory) -> Trajectory:
    """A global (file-world) trajectory as offsets from its first camera: c2w'[t] = inv(c2w[0]) · c2w[t]."""
    if traj.mode != "global":
        return traj
    rel = invert_se3(traj.c2w[0])[None] @ traj.c2w
    return Trajectory(rel, traj.K, traj.time, "relative", traj.name)


def read_text(path: Path) -> str:
    """The file as text; one-line errors for a missing or binary file."""
    try:
        return Path(path).read_text()
    except FileNotFoundError:
        raise InputError(f"trajectory file not found: {path}") from None
    except (OSError, UnicodeDecodeError) as e:
        raise InputError(f"{path}: cannot read it as text ({type(e).__name__})") from None
