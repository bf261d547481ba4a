"""gsdit's own ``trajectory.json`` (DESIGN.md): ``{"format": "gsdit-trajectory", "version": 1, ...}``."""

from __future__ import annotations

from pathlib import Path

from gsdit.camera.formats.base import CameraFormat, ExportContext, ImportContext
from gsdit.camera.trajectory import Trajectory, load_trajectory, save_trajectory

__all__ = ["FORMATS"]


def _detect(path: Path, head: str) -> bool:
    return path.suffix.lower() == ".json" and '"gsdit-trajectory"' in head


def _read(path: Path, ctx: ImportContext) -> list[Trajectory]:
    return [load_trajectory(path)]


def _write(traj: Trajectory, path: Path, ctx: ExportContext) -> None:
    save_trajectory(traj, path)


FORMATS = [
    CameraFormat(
        name="gsdit",
        description="gsdit trajectory.json (OpenCV c2w, optional per-frame K and time)",
        suffixes=(".json",),
        detect=_detect,
        read=_read,
        write=_write,
    )
]
