"""Camera paths from other tools, in and out (``gsdit trajectory convert``, ``--trajectory FILE``).

Each module of this package defines ``FORMATS``: a list of :class:`~gsdit.camera.formats.base.CameraFormat`
(reader, optional writer, detector). :func:`read_cameras` detects the format of a file by its content
(or takes ``fmt``), :func:`write_cameras` writes one trajectory in a format that has a writer. The
conventions of every format, and how each maps to gsdit's, are in ``docs/cameras.md``.
"""

from __future__ import annotations

import importlib
import pkgutil
from pathlib import Path

from gsdit.camera.formats.base import (
    HEAD_BYTES,
    CameraFormat,
    ExportContext,
    ImportContext,
    anchor_to_first,
)
from gsdit.camera.trajectory import Trajectory
from gsdit.errors import InputError

__all__ = [
    "CameraFormat",
    "ImportContext",
    "ExportContext",
    "anchor_to_first",
    "formats",
    "get_format",
    "detect_format",
    "read_cameras",
    "write_cameras",
]

_REGISTRY: dict[str, CameraFormat] = {}


def formats() -> dict[str, CameraFormat]:
    """Every format by name, in detection order (the modules of this package, alphabetically)."""
    if not _REGISTRY:
        for info in sorted(pkgutil.iter_modules(__path__), key=lambda m: m.name):
            if info.name == "base":
                continue
            module = importlib.import_module(f"{__name__}.{info.name}")
            for fmt in getattr(module, "FORMATS", ()):
                assert fmt.name not in _REGISTRY, f"camera format {fmt.name!r} defined twice"
                _REGISTRY[fmt.name] = fmt
    return _REGISTRY


def get_format(name: str) -> CameraFormat:
    fmts = formats()
    if name not in fmts:
        raise InputError(f"unknown camera format {name!r}; choose one of {', '.join(fmts)}")
    return fmts[name]


def _head(path: Path) -> str:
    try:
        with open(path, "rb") as f:
            return f.read(HEAD_BYTES).decode("utf-8", errors="replace")
    except FileNotFoundError:
        raise InputError(f"trajectory file not found: {path}") from None
    except OSError as e:
        raise InputError(f"{path}: cannot read it ({e.strerror or type(e).__name__})") from None


def detect_format(path: str | Path) -> CameraFormat:
    """The format of ``path`` by its content (suffix and first bytes); one line if none or several fit."""
    path = Path(path)
    if path.is_dir():
        raise InputError(f"{path} is a folder, not a camera-path file")
    head = _head(path)
    found = [f for f in formats().values() if f.detect(path, head)]
    if not found:
        raise InputError(
            f"{path}: not a camera path gsdit can read (pass --from; formats: {', '.join(formats())})"
        )
    if len(found) > 1:
        names = ", ".join(f.name for f in found)
        raise InputError(f"{path}: could be any of {names}; pass --from to say which")
    return found[0]


def read_cameras(
    path: str | Path, fmt: str | None = None, ctx: ImportContext | None = None
) -> list[Trajectory]:
    """The camera paths in ``path`` (several for multi-camera files), each validated as a Trajectory."""
    path = Path(path)
    f = get_format(fmt) if fmt is not None else detect_format(path)
    if not path.is_file():
        raise InputError(f"trajectory file not found: {path}")
    trajs = f.read(path, ctx or ImportContext())
    if not trajs:
        raise InputError(f"{path}: holds no camera path")
    return trajs


def write_cameras(traj: Trajectory, path: str | Path, fmt: str, ctx: ExportContext) -> Path:
    """Write ``traj`` to ``path`` in format ``fmt`` (atomically); returns the path."""
    f = get_format(fmt)
    if f.write is None:
        writable = ", ".join(n for n, g in formats().items() if g.write is not None)
        raise InputError(f"gsdit reads {fmt} but does not write it; it writes {writable}")
    path = Path(path)
    f.write(traj, path, ctx)
    return path
