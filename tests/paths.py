"""Paths the tests share: the repository root and the shared real recordings (``../shared/data``)."""

from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
DATA = REPO.parent / "shared" / "data"
