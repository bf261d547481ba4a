"""Paths the tests share: the repository root and the shared real recordings (``../shared/data``)."""

from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
DATA = REPO.parent / "shared" / "data"


def load_benchmark(name: str):
    """The module ``benchmarks/NAME.py``, imported by its path (benchmarks/ is no package)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location(f"bench_{name}", REPO / "benchmarks" / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod
