"""Fixtures of the viewer tests (imported as ``view.fixtures`` by tests/view and tests/reliability): a small
clip with depth, an output folder of ``gsdit render`` of it (with field.npz), and ``start_app``: every app
is started on 127.0.0.1 at a free port and stopped after the test."""

import socket

import numpy as np
import pytest
from cli_run import run

from gsdit.io.video import write_video
from gsdit.synth import make_scene, render_scene

T, H, W = 6, 40, 56


def free_local_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="session")
def clip_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("viewclip")
    r = render_scene(make_scene(seed=4, num_frames=T, height=H, width=W))
    write_video(d / "clip.mp4", r.rgb, fps=8, crf=12)
    np.save(d / "depth.npy", r.depth)
    return d


@pytest.fixture(scope="session")
def rendered(clip_dir, tmp_path_factory):
    """An output folder of ``gsdit render --save-field`` with two cameras."""
    out = tmp_path_factory.mktemp("viewout") / "out"
    argv = ["render", clip_dir / "clip.mp4", "--depth", clip_dir / "depth.npy", "--out", out, "--save-field"]
    argv += ["-t", "arcball:left:30", "-t", "zoom:1.5", "--backend", "cpu"]

    class _Cap:  # run() wants capsys; a session fixture has none
        def readouterr(self):
            return type("O", (), {"out": "", "err": ""})()

    code, _, _ = run(argv, _Cap())
    assert code == 0
    return out


@pytest.fixture
def start_app():
    """start_app(source, **kw) -> a ViewerApp on 127.0.0.1 at a free port; stopped after the test."""
    from gsdit.view.app import ViewerApp

    apps = []

    def start(source, **kw):
        kw.setdefault("port", free_local_port())
        app = ViewerApp(source, host="127.0.0.1", **kw)
        apps.append(app)
        return app

    yield start
    for app in apps:
        app.stop()
