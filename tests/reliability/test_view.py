"""Reliability of ``gsdit view``: a bad SOURCE, port, host or path name is answered in one line (exit 2
through the CLI, one InputError line through the Python API) and nothing is written.

``gsdit view`` is a new command: every case here is marked "(new command)" — there was no earlier
behaviour to be a defect.
"""

from __future__ import annotations

import shutil
import socket

import numpy as np
import pytest
from harness import assert_refused, snapshot
from view.fixtures import H, T, W, clip_dir, free_local_port, rendered, start_app  # noqa: F401

import gsdit.view.ports as ports
from gsdit.errors import InputError
from gsdit.io.video import write_video
from gsdit.synth import make_scene, render_scene


@pytest.fixture(scope="module")
def clip(tmp_path_factory):
    d = tmp_path_factory.mktemp("viewrel")
    r = render_scene(make_scene(seed=5, num_frames=T, height=H, width=W))
    write_video(d / "clip.mp4", r.rgb, fps=8, crf=12)
    np.save(d / "depth.npy", r.depth)
    return d


@pytest.fixture
def out(rendered, tmp_path):  # noqa: F811
    dst = tmp_path / "out"
    shutil.copytree(rendered, dst)
    return dst


def test_missing_source(tmp_path, capsys):
    """A SOURCE that does not exist: render's own words (new command)."""
    assert_refused(
        ["view", tmp_path / "nope.mp4", "--port", free_local_port()], tmp_path, capsys, "not found"
    )


def test_clip_without_depth(clip, tmp_path, capsys):
    """A clip without --depth: render's "no depth" line (new command)."""
    argv = ["view", clip / "clip.mp4", "--out", tmp_path / "o", "--port", free_local_port()]
    assert_refused(argv, tmp_path, capsys, "no depth", "--depth")


def test_clip_without_out(clip, tmp_path, capsys):
    """A clip needs --out, the folder the page writes into (new command)."""
    argv = ["view", clip / "clip.mp4", "--depth", clip / "depth.npy", "--port", free_local_port()]
    assert_refused(argv, clip, capsys, "--out")


def test_wrong_depth_shape(clip, tmp_path, capsys):
    """Depth of another size than the clip (new command)."""
    np.save(tmp_path / "d.npy", np.ones((T, H + 1, W), np.float32))
    argv = ["view", clip / "clip.mp4", "--depth", tmp_path / "d.npy", "--out", tmp_path / "o"]
    assert_refused(argv, tmp_path, capsys, "d.npy", "shape")


def test_output_folder_without_field(out, capsys):
    """An output folder rendered without --save-field, and no --depth to rebuild it (new command)."""
    (out / "field.npz").unlink()
    assert_refused(["view", out, "--port", free_local_port()], out.parent, capsys, "field.npz", "--depth")


def test_output_folder_with_another_out(out, tmp_path, capsys):
    """The page of an output folder writes into it: another --out is refused (new command)."""
    argv = ["view", out, "--out", tmp_path / "elsewhere", "--port", free_local_port()]
    assert_refused(argv, tmp_path, capsys, "--out")


def test_damaged_field(tmp_path, capsys):
    """A field.npz that is not one (new command)."""
    (tmp_path / "field.npz").write_bytes(b"PK\x03\x04 not a zip")
    argv = ["view", tmp_path / "field.npz", "--out", tmp_path / "o", "--port", free_local_port()]
    assert_refused(argv, tmp_path, capsys, "field.npz")


@pytest.mark.parametrize("port", ["70000", "-1"])
def test_port_out_of_range(out, capsys, port):
    """A port outside 0..65535 (new command)."""
    assert_refused(["view", out, "--port", port], out.parent, capsys, "--port")


def test_host_not_of_this_machine(out, capsys):
    """A host name that does not resolve (new command)."""
    assert_refused(["view", out, "--host", "no-such-host.invalid"], out.parent, capsys, "--host")


def test_host_address_not_here(out, capsys):
    """An address this machine does not have (TEST-NET-1): cannot listen there (new command)."""
    assert_refused(["view", out, "--host", "192.0.2.1"], out.parent, capsys, "--host", "cannot listen")


def test_every_port_taken(out, capsys, monkeypatch):
    """No free port among the ports tried: one line asking for another --port (new command)."""
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen(1)
        port = busy.getsockname()[1]
        monkeypatch.setattr(ports.free_port, "__defaults__", (1,))  # try only the busy port
        assert_refused(["view", out, "--port", port], out.parent, capsys, "--port", "another --port")


@pytest.mark.parametrize("name", ["../up", "sub/dir", "..", "/tmp/abs", "~home", ""])
def test_path_names_from_the_page(out, start_app, name):  # noqa: F811
    """Path names with separators, .. or absolute: one InputError line, nothing written (new command)."""
    from gsdit.pipeline.options import ClipOptions
    from gsdit.view.sources import load_view_source

    app = start_app(load_view_source(ClipOptions(video=out)))
    app.add_keyframe(np.eye(4))
    before = snapshot(out.parent)
    for call in (lambda: app.save_path(name, "gsdit"), lambda: app.render_path(name)):
        with pytest.raises(InputError) as e:
            call()
        assert "\n" not in str(e.value) and "Path name" in str(e.value)
    with pytest.raises(InputError, match="Save format"):
        app.save_path("fine", "unknown-format")
    assert snapshot(out.parent) == before
