"""Reading the project's .npz files (tracks.npz, field.npz) with one-line errors."""

from __future__ import annotations

import os
import zipfile
import zlib

import numpy as np

from gsdit.errors import InputError

__all__ = ["read_npz"]


def read_npz(path: str | os.PathLike, required: set[str], what: str) -> dict[str, np.ndarray]:
    """All arrays of ``path`` (no pickles); :class:`InputError` naming the file if it is missing,
    unreadable, or lacks a ``required`` key (``what`` names the format, e.g. "tracks.npz")."""
    try:
        with np.load(path, allow_pickle=False) as z:
            missing = set(required) - set(z.files)
            if missing:
                raise InputError(f"{path}: not a {what} file (missing {', '.join(sorted(missing))})")
            return {k: z[k] for k in z.files}
    except FileNotFoundError:
        raise InputError(f"{what} file not found: {path}") from None
    except (OSError, ValueError, zipfile.BadZipFile, zlib.error, EOFError) as e:
        if isinstance(e, InputError):
            raise
        raise InputError(f"{path}: cannot read {what} ({type(e).__name__}: {e})") from None
