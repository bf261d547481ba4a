"""The viewer's Python API (the page's logic without a browser): look through, render jobs, the output
folder rules and ports. Every app listens on 127.0.0.1 at a free port and is stopped by the fixture."""

import json
import shutil
import socket
import threading
import urllib.request

import numpy as np
import pytest
from view.fixtures import T

from gsdit.camera import load_trajectory
from gsdit.errors import InputError
from gsdit.field import render_field
from gsdit.io.video import read_video
from gsdit.pipeline.options import ClipOptions
from gsdit.view.app import DESIGNED, VIEWER
from gsdit.view.sources import load_view_source


@pytest.fixture
def out(rendered, tmp_path):
    """A copy of the rendered output folder (the tests write into it)."""
    dst = tmp_path / "out"
    shutil.copytree(rendered, dst)
    return dst


@pytest.fixture
def app(out, start_app):
    return start_app(load_view_source(ClipOptions(video=out)))


def _psnr(a, b):
    mse = np.mean((a.astype(np.float64) - b.astype(np.float64)) ** 2)
    return float("inf") if mse == 0 else 10 * np.log10(255.0**2 / mse)


def test_page_is_served_on_localhost(app):
    assert app.url == f"http://127.0.0.1:{app.port}"
    with urllib.request.urlopen(app.url, timeout=10) as r:
        assert r.status == 200


@pytest.mark.parametrize("camera", ["arcball-left-30", "zoom-1.5"])
def test_look_through_is_what_render_draws(app, camera):
    """The selected camera at time t is frame t of render_field on the same field and camera (exact)."""
    full = render_field(app.source.field, app.source.cameras[camera]).rgb_uint8()
    app.select_camera(camera)
    for t in (0, 3, T - 1):
        app.set_time(t)
        got = app.look_through()
        assert got.shape == full[t].shape and got.dtype == np.uint8
        assert _psnr(got, full[t]) >= 60.0
        np.testing.assert_array_equal(got, full[t])


def test_look_through_matches_the_decoded_guidance(app, out):
    """Against what `gsdit render` wrote (after video coding): close, as the browser test checks. The
    exact equality with the render is the test above; here x264 at crf 18 on this small random texture,
    rendered sharply (adaptive sizing), keeps ~33-34 dB, so the bound is 32 dB."""
    video, _ = read_video(out / "arcball-left-30" / "guidance.mp4")
    app.select_camera("arcball-left-30")
    app.set_time(2)
    assert _psnr(app.look_through(), video[2]) >= 32.0


def test_viewer_camera_at_the_source_sees_the_input(app):
    app.select_camera(VIEWER)
    app.set_viewer_camera(np.eye(4), app.source.K)
    app.set_time(1)
    from gsdit.camera import Trajectory

    static = Trajectory(np.repeat(np.eye(4)[None], T, 0), name="static")
    np.testing.assert_array_equal(app.look_through(), render_field(app.source.field, static).rgb_uint8()[1])


def test_designed_path_appears_with_two_keyframes(app):
    app.add_keyframe(np.eye(4))
    assert DESIGNED not in app.camera_names()
    app.set_time(T - 1)
    M = np.eye(4)
    M[0, 3] = 0.1
    app.add_keyframe(M)
    assert app.camera_names()[-1] == DESIGNED and app.gui_camera.options[-1] == DESIGNED
    app.select_camera(DESIGNED)
    want = render_field(app.source.field, app.design.trajectory()).rgb_uint8()[T - 1]
    np.testing.assert_array_equal(app.look_through(), want)
    app.delete_keyframe()
    assert DESIGNED not in app.camera_names() and app.camera == VIEWER


def test_render_job_runs_in_the_background_and_is_listed(app, out):
    app.add_keyframe(np.eye(4))
    app.set_time(T - 1)
    M = np.eye(4)
    M[:3, 3] = [0.1, 0.0, 0.05]
    app.add_keyframe(M)
    seen, threads = [], set()
    status = app._status

    def record(text):
        seen.append(text)
        threads.add(threading.current_thread().name)
        status(text)

    app._status = record
    job = app.render_path("trip")
    folder = job.result(timeout=120)
    assert folder == out / "trip"
    assert seen[0] == f"rendering 0/{T}" and f"rendering {T}/{T}" in seen and seen[-1] == "rendered trip"
    assert threads and threading.main_thread().name not in threads
    files = json.loads((out / "summary.json").read_text())["files"]
    assert {"trip/guidance.mp4", "trip/mask.mp4", "trip/trajectory.json"} <= set(files)
    np.testing.assert_allclose(
        load_trajectory(out / "trip" / "trajectory.json").c2w, app.design.trajectory().c2w
    )
    video, _ = read_video(out / "trip" / "guidance.mp4")
    assert video.shape[0] == T
    assert "trip" in app.camera_names()  # the rendered path is a camera of the folder now
    assert not [p for p in out.parent.iterdir() if p.name.startswith(".")]  # no temporary left


@pytest.mark.parametrize("name", ["../escape", "a/b", "..", "/abs", "a\\b", ""])
def test_path_names_that_leave_the_folder_are_refused(app, out, name):
    app.add_keyframe(np.eye(4))
    before = sorted(p.name for p in out.parent.iterdir())
    for call in (lambda: app.save_path(name, "gsdit"), lambda: app.render_path(name)):
        with pytest.raises(InputError, match="Path name"):
            call()
    assert sorted(p.name for p in out.parent.iterdir()) == before
    assert not (out / "escape.trajectory.json").exists()


def test_a_users_file_is_never_replaced(app, out):
    app.add_keyframe(np.eye(4))
    (out / "mine.trajectory.json").write_text("my notes")
    (out / "theirs").mkdir()
    (out / "theirs" / "notes.txt").write_text("keep")
    with pytest.raises(InputError, match="not a file gsdit wrote"):
        app.save_path("mine", "gsdit")
    with pytest.raises(InputError, match="did not write"):
        app.render_path("theirs")
    assert (out / "mine.trajectory.json").read_text() == "my notes"
    assert [p.name for p in (out / "theirs").iterdir()] == ["notes.txt"]
    app.save_path("designed", "gsdit")
    app.save_path("designed", "gsdit")  # gsdit's own file: replaced


def test_a_fresh_out_folder_gets_a_manifest(rendered, tmp_path, start_app):
    src = load_view_source(ClipOptions(video=rendered / "field.npz"), out=tmp_path / "new")
    app = start_app(src)
    app.add_keyframe(np.eye(4))
    app.save_path("p", "gsdit")
    doc = json.loads((tmp_path / "new" / "summary.json").read_text())
    assert doc["tool"] == "gsdit" and set(doc["files"]) == {"summary.json", "p.trajectory.json"}


def test_port_in_use_gives_the_next_free_port(out, start_app):
    src = load_view_source(ClipOptions(video=out))
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen(1)
        port = busy.getsockname()[1]
        app = start_app(src, port=port)
        assert app.port != port and app.port > port
        assert app.url.endswith(f":{app.port}")


def test_posed_field_designs_global_paths(rendered, tmp_path, start_app):
    """With --poses the world is the clip's: keyframes are world poses and the path is global."""
    from gsdit.pipeline.options import FieldOptions

    c2w = np.repeat(np.eye(4)[None], T, 0)
    c2w[:, 0, 3] = np.linspace(0.0, 0.2, T)  # the source camera trucks right
    np.save(tmp_path / "poses.npy", c2w)
    src = load_view_source(
        ClipOptions(video=rendered / "field.npz"),
        field_opts=FieldOptions(poses=tmp_path / "poses.npy"),
        out=tmp_path / "o",
    )
    app = start_app(src)
    app.add_keyframe(c2w[0])
    app.set_time(T - 1)
    app.add_keyframe(c2w[0])  # a camera that stays where the source camera started
    traj = app.design.trajectory()
    assert traj.mode == "global"
    app.select_camera(DESIGNED)
    want = render_field(src.field, traj, src_c2w=c2w).rgb_uint8()[T - 1]
    np.testing.assert_array_equal(app.look_through(), want)
    # a relative camera of the folder is drawn beside the moving source camera
    from gsdit.view.scene import world_poses

    cam = src.cameras["arcball-left-30"]
    np.testing.assert_allclose(world_poses(cam, c2w), c2w @ cam.c2w)
    assert app.render_path("still").result(timeout=120) == tmp_path / "o" / "still"
    assert load_trajectory(tmp_path / "o" / "still" / "trajectory.json").mode == "global"
