"""Reliability of the multi-reference options (``--references``, ``--motion``, ``--tracker``, ``--sizing``)
of ``gsdit render`` and ``gsdit eval novel-view``: refused in one line (exit 2), naming the option, nothing
created, and before depth or tracking runs (the pipeline's depth step is replaced by a failure here, so a
late check would show as a crash instead of a refusal).

"(defect before)": ``--references 0,99`` / ``10`` and ``--motion poses`` on an unposed clip were found only
after depth was estimated (``build_multi_reference``); ``--references 2 --tracks t.npz`` was refused naming
the ``--tracks`` / ``--field-from`` rule rather than the ``--references`` conflict; ``eval novel-view
--references 0,99`` / ``9`` were refused only after the first scene was ray-cast. The rest: clean before.
"""

from __future__ import annotations

import pytest
from harness import assert_refused


def _boom(*args, **kwargs):
    raise AssertionError("the refusal came after the heavy work started")


@pytest.fixture
def no_depth_work(monkeypatch):
    """Depth and tracking fail loudly if a case reaches them."""
    monkeypatch.setattr("gsdit.pipeline.render.with_depth", _boom)
    monkeypatch.setattr("gsdit.tracking.make_tracker", _boom)


@pytest.mark.parametrize(
    "extra,needle",
    [
        (["--references", "0,99"], "--references"),  # the clip has 9 frames (defect before: after depth)
        (["--references", "10"], "--references"),
        (["--references", "x"], "--references"),
        (["--references", "0"], "--references"),
        (["--references", "1,,x"], "--references"),
        (["--references", "2", "--motion", "poses"], "--motion"),  # unposed clip (defect before: late)
        (["--references", "2", "--motion", "sideways"], "--motion"),
        (["--references", "2", "--tracker", "nope"], "--tracker"),
        (["--sizing", "nope"], "--sizing"),
        (["--references", "2", "--static-frame", "0"], "--references"),
    ],
)
def test_render_reference_options(user_clip, tmp_path, capsys, no_depth_work, extra, needle):
    argv = ["render", user_clip / "clip.mp4", "--depth", user_clip / "depth.npy", *extra]
    assert_refused([*argv, "-t", "static", "--out", tmp_path / "out"], tmp_path, capsys, needle)


def test_render_references_with_tracks_file(user_clip, tmp_path, capsys, no_depth_work):
    """--references builds its own field: a --tracks file is a conflict named as such (defect before: the
    --field-from rule answered)."""
    (tmp_path / "t.npz").write_bytes(b"")
    argv = ["render", user_clip / "clip.mp4", "--depth", user_clip / "depth.npy", "--references", "2"]
    argv += ["--tracks", tmp_path / "t.npz", "-t", "static", "--out", tmp_path / "out"]
    assert_refused(argv, tmp_path, capsys, "--references", "--tracks")


@pytest.mark.parametrize("refs", ["x", "0", "0,99", "9"])
def test_eval_novel_view_references(tmp_path, capsys, monkeypatch, refs):
    """Bad --references for the synthetic benchmark (8 frames): refused before any scene is ray-cast."""
    monkeypatch.setattr("gsdit.eval.novel_view.render_scene", _boom)
    argv = ["eval", "novel-view", "--data", "synth", "--videos", "1", "--frames", "8", "--size", "32"]
    assert_refused([*argv, "--references", refs], tmp_path, capsys, "--references")
