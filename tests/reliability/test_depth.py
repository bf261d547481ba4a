"""Reliability of where `gsdit render` gets its depth: no depth offline (the default depth model cannot be
loaded), and the completion flag on depth without holes."""

from __future__ import annotations

import json

import numpy as np
from cli_run import run
from harness import assert_refused


def _offline(monkeypatch, cache) -> None:
    import huggingface_hub.constants as hc

    monkeypatch.setenv("HF_HUB_OFFLINE", "1")
    monkeypatch.setattr(hc, "HF_HUB_OFFLINE", True)
    monkeypatch.setenv("HF_HOME", str(cache))
    monkeypatch.setattr(hc, "HF_HUB_CACHE", str(cache / "hub"))


def test_weights_no_depth_offline(user_clip, tmp_path, tmp_path_factory, capsys, monkeypatch):
    """No --depth, a clip without depth and no hub: the default depth model is unavailable — one line naming
    it and what to pass instead, exit 2, nothing created (clean before: every clip without --depth was
    refused in one line)."""
    _offline(monkeypatch, tmp_path_factory.mktemp("hf-cache"))
    argv = ["render", user_clip / "clip.mp4", "-t", "arcball:left", "--out", tmp_path / "X"]
    line = assert_refused(argv, tmp_path, capsys, "Depth-Anything-V2-Small-hf", "offline", "--depth DIR")
    assert "huggingface-cli download" in line


def test_weights_no_depth_offline_depth_command(user_clip, tmp_path, tmp_path_factory, capsys, monkeypatch):
    """`gsdit depth` without --model uses the same default and refuses offline the same way (clean before:
    --model was required)."""
    _offline(monkeypatch, tmp_path_factory.mktemp("hf-cache"))
    argv = ["depth", user_clip / "clip.mp4", "--out", tmp_path / "d.npz"]
    assert_refused(argv, tmp_path, capsys, "default depth model", "--depth DIR")


def test_silent_complete_depth_without_holes_changes_nothing(user_clip, tmp_path, capsys):
    """--complete-depth (the default) on dense depth: the same field as --no-complete-depth, and the
    summary says nothing was completed (clean before: there was no completion)."""
    base = ["render", user_clip / "clip.mp4", "--depth", user_clip / "depth.npy", "-t", "arcball:left"]
    base += ["--save-field"]
    outs = {}
    for flag in ("--complete-depth", "--no-complete-depth"):
        out = tmp_path / flag.strip("-")
        code, _, err = run([*base, flag, "--out", out], capsys)
        assert code == 0, err
        outs[flag] = out
    on, off = outs.values()
    for out in (on, off):
        summary = json.loads((out / "summary.json").read_text())
        assert summary["depth"] == {"completed_fraction": 0.0, "missing_fraction": 0.0}
    with np.load(on / "field.npz") as a, np.load(off / "field.npz") as b:
        assert a.files == b.files
        for key in a.files:
            np.testing.assert_array_equal(a[key], b[key], err_msg=key)
