"""Malicious files for every loader that reads a user's binary file: nothing in them ever runs.

Each payload's ``__reduce__`` would create a marker file; every test asserts the marker never appears and
the loader answers in one line. TAP-Vid/TAPVid-3D pickles are in test_eval.py, npz/npy object arrays in
test_io.py and test_field.py, YAML tags in test_dit.py.
"""

import os
import pickle
import zipfile
from pathlib import Path

import numpy as np
import pytest
import torch
from cli_run import run
from harness import assert_one_line_error, assert_refused

from gsdit.errors import InputError


class _Payload:
    def __init__(self, marker: Path):
        self.marker = str(marker)

    def __reduce__(self):
        return (os.system, (f"touch {self.marker}",))


def _evil_pth(path: Path, marker: Path) -> Path:
    """A torch zip checkpoint whose pickle calls os.system (torch.save of an object that reduces to it)."""
    torch.save({"model": _Payload(marker)}, path)
    assert zipfile.is_zipfile(path)
    return path


def test_pickle_cotracker_pth_never_runs(tmp_path):
    """A CoTracker3 .pth with a payload: weights_only=True refuses it (clean before)."""
    from gsdit.tracking.cotracker import load_cotracker3

    marker = tmp_path / "ran"
    with pytest.raises(InputError, match="evil.pth"):
        load_cotracker3(_evil_pth(tmp_path / "evil.pth", marker))
    assert not marker.exists()


def test_pickle_cotracker_pth_from_the_cli(user_clip, tmp_path, capsys):
    """gsdit track --init cotracker3 --init-weights evil.pth (clean before)."""
    marker = tmp_path / "ran"
    evil = _evil_pth(tmp_path / "evil.pth", marker)
    argv = ["track", user_clip / "clip.mp4", "--depth", user_clip / "depth.npy", "--init", "cotracker3"]
    argv += ["--init-weights", evil, "--out", tmp_path / "t.npz"]
    assert_refused(argv, tmp_path, capsys, "evil.pth")
    assert not marker.exists()


def test_pickle_tracker_checkpoint_never_runs(tmp_path):
    """A tracker run whose optimizer.pt carries a payload: resume refuses it (clean before)."""
    from safetensors.torch import save_file

    from gsdit.tracking.checkpoints import _read_checkpoint
    from gsdit.tracking.model import D3DPT, D3DPTConfig

    net = D3DPT(D3DPTConfig())
    ckpt = tmp_path / "step-1"
    ckpt.mkdir()
    save_file(net.state_dict(), str(ckpt / "model.safetensors"))
    marker = tmp_path / "ran"
    _evil_pth(ckpt / "optimizer.pt", marker)
    (ckpt / "state.json").write_text('{"step": 1, "elapsed_s": 1.0}')
    with pytest.raises(InputError, match="optimizer.pt"):
        _read_checkpoint(ckpt, net)
    assert not marker.exists()


def test_pickle_poses_npy_never_runs(user_clip, tmp_path, capsys):
    """gsdit render --poses evil.npy (a pickled object array) (clean before: NumPy refuses pickles)."""
    marker = tmp_path / "ran"
    evil = tmp_path / "evil.npy"
    with open(evil, "wb") as f:
        np.save(f, np.array([_Payload(marker)], dtype=object), allow_pickle=True)
    argv = ["render", user_clip / "clip.mp4", "--depth", user_clip / "depth.npy", "-t", "static"]
    assert_refused([*argv, "--poses", evil, "--out", tmp_path / "o"], tmp_path, capsys, "evil.npy")
    assert not marker.exists()


def test_pickle_raw_pickle_as_depth_never_runs(user_clip, tmp_path, capsys):
    """A bare pickle named depth.npy (clean before)."""
    marker = tmp_path / "ran"
    evil = tmp_path / "d.npy"
    evil.write_bytes(pickle.dumps(_Payload(marker)))
    argv = ["render", user_clip / "clip.mp4", "--depth", evil, "-t", "static", "--out", tmp_path / "o"]
    code, _, err = run(argv, capsys)
    assert_one_line_error(code, err, "d.npy")
    assert not marker.exists()


def test_pickle_damaged_npz_in_one_line(tmp_path):
    """A truncated tracks.npz / field.npz gave a BadZipFile traceback (defect before)."""
    from gsdit.field import load_field
    from gsdit.io.tracks import load_tracks

    np.savez(tmp_path / "t.npz", xy=np.zeros((2, 4, 4, 2), np.float32), depth=np.ones((2, 4, 4), np.float32))
    data = (tmp_path / "t.npz").read_bytes()
    (tmp_path / "t.npz").write_bytes(data[: len(data) // 2])
    for load in (load_tracks, load_field):
        with pytest.raises(InputError, match="t.npz"):
            load(tmp_path / "t.npz")
