"""`gsdit generate` on a clip longer than the model's window: every frame generated, the windows and seam
ratios in summary.json (tiny random GS-DiT: the frames are noise, only the wiring is checked)."""

import json

import numpy as np
import pytest
from cli_run import run

from gsdit.io.video import read_video, write_video


@pytest.fixture(scope="module")
def long_clip(tmp_path_factory):
    """A 23-frame 32x48 synthetic clip with its depth (the tiny GS-DiT's native window is 9 frames)."""
    from gsdit.synth import make_scene, render_scene

    d = tmp_path_factory.mktemp("long")
    r = render_scene(make_scene(seed=1, num_frames=23, height=32, width=48))
    write_video(d / "clip.mp4", r.rgb, fps=8, crf=12)
    np.save(d / "depth.npy", r.depth)
    return d


@pytest.mark.parametrize("mode", ["condition", "blend"])
def test_generate_a_clip_longer_than_one_window(long_clip, tmp_path, capsys, mode):
    from gsdit.dit.tiny import save_tiny_gsdit

    dit = save_tiny_gsdit(tmp_path / "dit")
    out = tmp_path / "gen"
    argv = ["generate", long_clip / "clip.mp4", "--depth", long_clip / "depth.npy", "-t", "orbit:left:10"]
    argv += ["--dit", dit, "--steps", 1, "--overlap", 5, "--long-mode", mode, "--size", "32x48", "--out", out]
    code, _, err = run(argv, capsys)
    assert code == 0, err
    gen, _ = read_video(out / "orbit-left-10" / "generated.mp4")
    assert gen.shape == (23, 32, 48, 3)
    summary = json.loads((out / "summary.json").read_text())
    g = summary["generate"]
    assert (g["window"], g["overlap"], g["long_mode"]) == (9, 5, mode)
    (cam,) = g["cameras"]
    assert cam["frames"] == 23 and cam["padded_frames"] == 25
    assert cam["windows"] == [[0, 9], [4, 13], [8, 17], [12, 21], [16, 25]]
    seams = cam["seams"]
    assert len(seams["seams"]) == 4 and len(seams["differences"]) == 22
    assert all(s["ratio"] is not None and s["ratio"] > 0 for s in seams["seams"])
    assert "orbit-left-10/generated.mp4" in summary["files"]


def test_without_size_the_clip_is_generated_at_the_dit_native_size(long_clip, tmp_path, capsys):
    from gsdit.dit.tiny import TinySpec, save_tiny_gsdit

    dit = save_tiny_gsdit(
        tmp_path / "dit", TinySpec(num_layers=1, sample_height=2, sample_width=4, sample_frames=9)
    )
    out = tmp_path / "gen"
    argv = [
        "generate",
        long_clip / "clip.mp4",
        "--depth",
        long_clip / "depth.npy",
        "-t",
        "static",
        "--frames",
        9,
    ]
    code, _, err = run([*argv, "--dit", dit, "--steps", 1, "--out", out], capsys)
    assert code == 0, err
    gen, _ = read_video(out / "static" / "generated.mp4")
    guide, _ = read_video(out / "static" / "guidance.mp4")
    assert gen.shape == guide.shape == (9, 16, 32, 3)  # latent 2x4 x the VAE's 8, not the clip's 32x48
