"""Reliability of long-video generation (``gsdit generate --window/--overlap/--long-mode`` and
``generate_from_guidance``): a window that is not 8k+1, an overlap that is not whole latent frames or leaves
no new frames, an unknown mode — each refused in one line before anything is loaded, rendered or written.
The options are new, so every case was answered by their checks from the start ("clean before")."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from harness import assert_refused

from gsdit.dit.generate import generate_from_guidance
from gsdit.errors import InputError
from gsdit.io.video import write_video


@pytest.fixture
def clip(tmp_path) -> Path:
    d = tmp_path / "in"
    d.mkdir()
    write_video(d / "clip.mp4", np.full((9, 32, 32, 3), 128, np.uint8), fps=8)
    np.save(d / "depth.npy", np.full((9, 32, 32), 2.0, np.float32))
    return d


@pytest.fixture(scope="module")
def tiny_gsdit(tmp_path_factory) -> Path:
    from gsdit.dit.tiny import save_tiny_gsdit

    return save_tiny_gsdit(tmp_path_factory.mktemp("tiny-gsdit-long") / "dit")


def _generate(tmp_path: Path, clip: Path, dit: Path, *args) -> list:
    argv = ["generate", clip / "clip.mp4", "--depth", clip / "depth.npy", "-t", "static", "--dit", dit]
    return [*argv, "--out", tmp_path / "o", *args]


@pytest.mark.parametrize(
    "args, needle",
    [
        (["--window", "50"], "--window"),
        (["--window", "1"], "--window"),
        (["--window", "-7"], "--window"),
        (["--overlap", "4"], "--overlap"),
        (["--overlap", "0"], "--overlap"),
        (["--window", "17", "--overlap", "17"], "--overlap"),
        (["--window", "17", "--overlap", "25"], "--overlap"),
        (["--long-mode", "stitch"], "--long-mode"),
    ],
)
def test_generate_bad_window_options_refused_before_loading(tmp_path, capsys, clip, args, needle):
    """A window that is not 8k+1, an overlap not 4m+1 or not below the window, an unknown long mode
    (clean before: new options, checked with the other sampling options before the model is loaded)."""
    (tmp_path / "dit").mkdir()  # an empty folder: loading it would fail later, with another message
    assert_refused(_generate(tmp_path, clip, tmp_path / "dit", *args), tmp_path, capsys, needle)


def test_generate_overlap_too_large_for_the_models_window(tmp_path, capsys, clip, tiny_gsdit):
    """``--overlap 9`` with a model whose native window is 9 frames leaves no new frames (clean before: new
    option): refused once the model is loaded, before any rendering."""
    line = assert_refused(
        _generate(tmp_path, clip, tiny_gsdit, "--overlap", "9"), tmp_path, capsys, "--overlap 9"
    )
    assert "native window of 9" in line


@pytest.mark.parametrize(
    "kwargs, needle",
    [
        (dict(window=48), "--window"),
        (dict(overlap=6), "--overlap"),
        (dict(long_mode="tile"), "--long-mode"),
    ],
)
def test_generate_library_window_options_checked_before_loading(tmp_path, kwargs, needle):
    """generate_from_guidance with a bad window / overlap / mode (clean before: new options): InputError
    before the (missing) checkpoint is even looked at."""
    with pytest.raises(InputError, match=needle):
        generate_from_guidance([np.zeros((9, 32, 32, 3), np.uint8)], tmp_path / "missing", **kwargs)
