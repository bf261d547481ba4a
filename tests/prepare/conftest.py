"""The ``gsdit prepare`` tests: their corpus helpers (``prepare_corpus``) import by bare name, and one local
Ray with 2 CPUs per test module that asks for it (starting Ray costs seconds)."""

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))


@pytest.fixture(scope="module")
def ray_local():
    """A local Ray with 2 CPUs for the module; ``gsdit prepare`` in this process uses it as it is."""
    import ray

    if ray.is_initialized():
        ray.shutdown()
    ray.init(address="local", num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield
    ray.shutdown()
