"""`gsdit render --ply --ply-sequence`: frame 0 and every frame as 3DGS .ply files, listed in the manifest."""

import json

import numpy as np
import pytest
from cli_run import run

from gsdit.field import read_ply
from gsdit.io.video import write_video

T, H, W = 3, 16, 24


@pytest.fixture(scope="module")
def clip(tmp_path_factory):
    d = tmp_path_factory.mktemp("ply-clip")
    frames = np.random.default_rng(0).random((T, H, W, 3)).astype(np.float32)
    write_video(d / "clip.mp4", frames, fps=8, crf=10)
    depth = np.full((T, H, W), 2.0, np.float32)
    depth[1, :4] = 0  # fewer Gaussians in frame 1
    np.save(d / "depth.npy", depth)
    return d


def _argv(clip, out, *extra):
    return ["render", clip / "clip.mp4", "--depth", clip / "depth.npy", "-t", "static", "--out", out, *extra]


def test_ply_sequence_flag(clip, tmp_path, capsys):
    out = tmp_path / "out"
    code, _, err = run(_argv(clip, out, "--ply", "--ply-sequence", "--no-complete-depth"), capsys)
    assert code == 0, err
    names = [f"field_ply/frame_{t:05d}.ply" for t in range(T)]
    counts = [len(read_ply(out / n)["x"]) for n in names]
    assert counts == [H * W, H * W - 4 * W, H * W]
    np.testing.assert_array_equal(read_ply(out / "field_t0.ply")["x"], read_ply(out / names[0])["x"])
    index = json.loads((out / "field_ply" / "index.json").read_text())
    assert [e["file"] for e in index["frames"]] == [n.split("/")[1] for n in names]
    assert index["coordinates"] == "camera" and index["fps"] == 8
    files = json.loads((out / "summary.json").read_text())["files"]
    assert set(names) | {"field_ply/index.json", "field_t0.ply"} <= set(files)
    # a rerun with --overwrite and without the flag removes gsdit's sequence and keeps the user's file
    (out / "notes.txt").write_text("mine")
    code, _, err = run(_argv(clip, out, "--overwrite"), capsys)
    assert code == 0, err
    assert not (out / "field_ply").exists() or not list((out / "field_ply").iterdir())
    assert (out / "notes.txt").read_text() == "mine"
