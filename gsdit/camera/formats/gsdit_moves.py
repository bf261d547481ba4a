"""gsdit's keyframed-moves JSON (``{"format": "gsdit-moves", "version": 1, ...}``, :mod:`gsdit.camera.moves`).

It needs the clip (length, K, subject depth) to become cameras, so it is read, never written.
"""

from __future__ import annotations

from pathlib import Path

from gsdit.camera.formats.base import CameraFormat, ImportContext
from gsdit.camera.intrinsics import default_K
from gsdit.camera.moves import load_moves
from gsdit.camera.trajectory import Trajectory
from gsdit.errors import InputError

__all__ = ["FORMATS"]


def _detect(path: Path, head: str) -> bool:
    return path.suffix.lower() == ".json" and '"gsdit-moves"' in head


def _read(path: Path, ctx: ImportContext) -> list[Trajectory]:
    if ctx.num_frames is None:
        raise InputError(f"{path}: a gsdit-moves file needs the clip's frame count (pass --frames)")
    if ctx.K is not None:
        K = ctx.K
    elif ctx.width is not None and ctx.height is not None:
        K = default_K(ctx.width, ctx.height)
    else:
        raise InputError(f"{path}: a gsdit-moves file needs the clip's size (pass --size)")
    return [load_moves(path, ctx.num_frames, K, ctx.subject_depth)]


FORMATS = [
    CameraFormat(
        name="gsdit-moves",
        description="gsdit keyframed camera moves (pan, tilt, dolly, orbit, zoom, ...) with re-timing",
        suffixes=(".json",),
        detect=_detect,
        read=_read,
    )
]
