"""Test-suite set-up: ``tests/`` mirrors ``gsdit/``; the helpers beside this file (``cli_run``, ``paths``,
``reliability/harness``) import by their bare names."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
sys.path.insert(0, str(Path(__file__).parent / "reliability"))
