"""Fixtures of the viewer's browser test: headless Chromium (skips when it is not installed), a rendered
synthetic clip and a running ``gsdit view`` on 127.0.0.1, stopped at teardown."""

import importlib.util
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))
from browser import find_browser, start_browser  # noqa: E402
from served import Server, free_port, render_clip  # noqa: E402


@pytest.fixture(scope="module")
def browser():
    found, reason = find_browser()
    if found is None:
        pytest.skip(reason)
    b = start_browser()
    yield b
    b.quit()


@pytest.fixture(scope="module")
def rendered(browser, tmp_path_factory):
    if importlib.util.find_spec("gsdit.view") is None:
        pytest.skip("gsdit.view (the viewer) is not on this branch")
    return render_clip(tmp_path_factory.mktemp("clip"))


@pytest.fixture(scope="module")
def viewer(rendered):
    s = Server(rendered, free_port())
    yield s
    s.stop()
