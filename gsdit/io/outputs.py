"""Checks that an output can be written, made before any work (and creating nothing).

A run that computes for an hour and then finds that ``--out`` sits below a regular file, or in a folder it
may not write, has wasted the hour: commands call these first. Room on the disk cannot be promised ahead;
a write that runs out of it fails cleanly instead (:mod:`gsdit.io.atomic`).
"""

from __future__ import annotations

import os
from pathlib import Path

from gsdit.errors import InputError

__all__ = ["check_writable_dir", "check_output_file"]


def _existing_ancestor(path: Path) -> Path:
    p = path
    while not p.exists() and p != p.parent:
        p = p.parent
    return p


def _check_parent(path: Path, flag: str) -> None:
    """The nearest existing folder above ``path`` is a writable folder (so ``path`` can be made)."""
    p = _existing_ancestor(path.parent)
    if not p.is_dir():
        raise InputError(f"{flag} {path}: cannot create its folder ({p} is not a folder)")
    if not os.access(p, os.W_OK | os.X_OK):
        raise InputError(f"{flag} {path}: folder {p} is not writable")


def check_output_file(
    path: str | os.PathLike, flag: str, suffix: str | tuple[str, ...] | None = None
) -> Path:
    """``path`` can later be written as a file: the right ``suffix`` (one or several, e.g. ``".npz"``),
    not a folder, and its folder exists writable or can be created. Returns ``path`` as a Path."""
    path = Path(path)
    if suffix is not None:
        allowed = (suffix,) if isinstance(suffix, str) else tuple(suffix)
        if path.suffix.lower() not in allowed:
            raise InputError(f"{flag} {path} must end in {' or '.join(allowed)}")
    if path.is_dir():
        raise InputError(f"{flag} {path} is a folder")
    _check_parent(path, flag)
    return path


def check_writable_dir(path: str | os.PathLike, flag: str) -> Path:
    """``path`` can later be written as a folder: an existing writable folder, or one that can be
    created (its nearest existing parent is a writable folder). Returns ``path`` as a Path."""
    path = Path(path)
    if path.exists():
        if not path.is_dir():
            raise InputError(f"{flag} {path} is a file, not a folder")
        if not os.access(path, os.W_OK | os.X_OK):
            raise InputError(f"{flag} {path}: folder is not writable")
    _check_parent(path, flag)
    return path
