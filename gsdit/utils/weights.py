"""Where the weights shipped with gsdit live (the D3D-PT tracker, the small CPU-trained GS-DiT)."""

from __future__ import annotations

import os
import sysconfig
from pathlib import Path

__all__ = ["weight_dirs", "locate", "shipped_dit"]

DEFAULT_DIT_NAME = "gsdit-dit-cpu-small"


def weight_dirs() -> list[Path]:
    """The repository's ``weights/`` (a source checkout or an editable install), then
    ``<prefix>/share/gsdit/weights`` (a wheel install: pyproject's data-files)."""
    repo = Path(__file__).resolve().parents[2] / "weights"
    installed = Path(sysconfig.get_paths()["data"]) / "share" / "gsdit" / "weights"
    return [repo, installed]


def locate(name: str, marker: str, dirs: list[Path] | None = None) -> Path:
    """Shipped weights ``NAME``: ``$GSDIT_WEIGHTS/NAME`` when that variable is set, else ``d/NAME`` for the
    first of ``dirs`` (default :func:`weight_dirs`) holding the file ``d/marker``; the first directory's
    ``NAME`` when none does, so that the error names where it was looked for."""
    root = os.environ.get("GSDIT_WEIGHTS")
    if root:
        return Path(root) / name
    dirs = weight_dirs() if dirs is None else dirs
    for d in dirs:
        if (d / marker).is_file():
            return d / name
    return dirs[0] / name


def shipped_dit(name: str = DEFAULT_DIT_NAME) -> Path:
    """The shipped GS-DiT pipeline folder ``NAME`` (:func:`locate`, marked by ``NAME/model_index.json``)."""
    return locate(name, f"{name}/model_index.json")
