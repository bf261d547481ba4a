"""The viewer tests' fixtures live in ``view.fixtures`` (shared with tests/reliability/test_view.py)."""

from view.fixtures import clip_dir, rendered, start_app  # noqa: F401
