"""Test-suite set-up: ``tests/`` mirrors ``gsdit/``; the helpers beside this file (``cli_run``, ``paths``,
``reliability/harness``) import by their bare names."""

import os
import sys
from pathlib import Path

# No model hub is reachable from the tests: fail at once instead of retrying a connection for ~30 s (the
# default depth model of a clip without depth, gsdit.depth.DEFAULT_DEPTH_MODEL, is looked up there).
os.environ.setdefault("HF_HUB_OFFLINE", "1")

sys.path.insert(0, str(Path(__file__).parent))
sys.path.insert(0, str(Path(__file__).parent / "reliability"))
