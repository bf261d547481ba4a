"""Names and relative paths that come from users or from files, checked before they are joined to a folder.

``safe_name(value, what)`` accepts one plain path component (a run name, a sample name): no separators, no
``.``/``..``, not absolute, no NUL. ``inside(root, rel, what)`` joins a relative path read from a manifest to
its root and refuses one that leaves it (absolute, ``..``, or a symlink out of it).
"""

from __future__ import annotations

import os
from pathlib import Path, PurePosixPath, PureWindowsPath

from gsdit.errors import InputError

__all__ = ["safe_name", "inside"]

_SEPARATORS = ("/", "\\") + tuple(s for s in (os.sep, os.altsep) if s)


def safe_name(value: str, what: str) -> str:
    """``value`` if it is one plain file or folder name, else an :class:`InputError` naming ``what``."""
    if not isinstance(value, str) or not value.strip():
        raise InputError(f"{what} must be a non-empty name, got {value!r}")
    if value in (".", "..") or any(s in value for s in _SEPARATORS) or "\0" in value:
        raise InputError(f"{what} must be a plain name (no '/', '\\', '..' or absolute path), got {value!r}")
    if PureWindowsPath(value).drive or value.startswith("~"):
        raise InputError(f"{what} must be a plain name, not a path, got {value!r}")
    return value


def inside(root: str | os.PathLike, rel: str, what: str) -> Path:
    """``root / rel`` for a relative path ``rel`` (``/``-separated) that stays below ``root``."""
    if not isinstance(rel, str) or not rel or "\0" in rel:
        raise InputError(f"{what}: expected a relative path, got {rel!r}")
    parts = PurePosixPath(rel.replace("\\", "/"))
    if parts.is_absolute() or PureWindowsPath(rel).drive or ".." in parts.parts:
        raise InputError(f"{what}: path {rel!r} leaves its folder {root}")
    root = Path(root)
    path = root.joinpath(*parts.parts)
    real_root = root.resolve()
    if not path.resolve().is_relative_to(real_root):
        raise InputError(f"{what}: path {rel!r} leads out of its folder {root} (a link)")
    return path
