"""Where the weights shipped with gsdit live (the D3D-PT tracker, the small CPU-trained GS-DiT)."""

from __future__ import annotations

import os
import sysconfig
from pathlib import Path

__all__ = ["weight_dirs", "shipped_dit"]

DEFAULT_DIT_NAME = "gsdit-dit-cpu-small"


def weight_dirs() -> list[Path]:
    """The repository's ``weights/`` (a source checkout or an editable install), then
    ``<prefix>/share/gsdit/weights`` (a wheel install: pyproject's data-files)."""
    repo = Path(__file__).resolve().parents[2] / "weights"
    installed = Path(sysconfig.get_paths()["data"]) / "share" / "gsdit" / "weights"
    return [repo, installed]


def shipped_dit(name: str = DEFAULT_DIT_NAME) -> Path:
    """The shipped GS-DiT pipeline folder ``NAME``: ``$GSDIT_WEIGHTS/NAME`` when that variable is set, else
    the first of :func:`weight_dirs` holding ``NAME/model_index.json`` (the repository's when none does,
    so that the error names where it was looked for)."""
    root = os.environ.get("GSDIT_WEIGHTS")
    if root:
        return Path(root) / name
    dirs = weight_dirs()
    for d in dirs:
        if (d / name / "model_index.json").is_file():
            return d / name
    return dirs[0] / name
