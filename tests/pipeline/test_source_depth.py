"""Where `gsdit render` gets its depth (gsdit.pipeline.source): the completion of holes (on by default,
recorded in summary.json, off with --no-complete-depth), and the default depth model when no depth is given
(offline: one line before any output; a local copy: it runs)."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest
from cli_run import run

from gsdit.field import load_field
from gsdit.io.video import write_video

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "depth"))
from test_depth import tiny_depth_anything  # noqa: E402  (the tiny random Depth Anything of tests/depth)


@pytest.fixture(scope="module")
def holed_clip(tmp_path_factory):
    """A 5-frame 48x64 synthetic clip (mp4), its depth with holes (npy), the same as an RGB-D folder."""
    from gsdit.synth import make_scene, render_scene

    d = tmp_path_factory.mktemp("holed")
    r = render_scene(make_scene(seed=2, num_frames=5, height=48, width=64))
    write_video(d / "clip.mp4", r.rgb, fps=8, crf=12)
    depth = r.depth.copy()
    rng = np.random.default_rng(0)
    holes = rng.random(depth.shape) < 0.08
    holes[:, 10:16, 20:30] = True
    depth[holes] = 0
    np.save(d / "depth.npy", depth)
    rgbd = d / "rgbd"
    rgbd.mkdir()
    for t in range(5):
        cv2.imwrite(str(rgbd / f"frame-{t:06d}.color.png"), r.rgb[t, :, :, ::-1])
        cv2.imwrite(str(rgbd / f"frame-{t:06d}.depth.png"), np.round(depth[t] * 1000).astype(np.uint16))
    K = np.array([[60.0, 0, 32], [0, 60.0, 24], [0, 0, 1]])
    np.savetxt(rgbd / "camera-intrinsics.txt", K)
    return d, holes


def summary(out: Path) -> dict:
    return json.loads((out / "summary.json").read_text())


@pytest.mark.parametrize("source", ["npy", "rgbd"])
def test_render_completes_depth_holes_and_records_them(holed_clip, tmp_path, capsys, source):
    d, holes = holed_clip
    clip = [d / "clip.mp4", "--depth", d / "depth.npy"] if source == "npy" else [d / "rgbd"]
    on, off = tmp_path / "on", tmp_path / "off"
    code, _, err = run(["render", *clip, "-t", "static", "--out", on, "--save-field"], capsys)
    assert code == 0, err
    argv = ["render", *clip, "-t", "static", "--out", off, "--no-complete-depth", "--save-field"]
    code, _, err = run(argv, capsys)
    assert code == 0, err
    s_on, s_off = summary(on), summary(off)
    np.testing.assert_allclose(s_on["depth"]["completed_fraction"], holes.mean(), atol=1e-6)
    assert s_on["depth"]["missing_fraction"] == 0.0
    assert s_off["depth"] == {"completed_fraction": 0.0, "missing_fraction": pytest.approx(holes.mean())}
    # Every pixel is lifted with completion; the holes stay holes (no Gaussian, less coverage) without.
    f_on, f_off = load_field(on / "field.npz"), load_field(off / "field.npz")
    assert f_on.alive is None or f_on.alive.all()
    np.testing.assert_allclose(f_off.alive.mean(), 1 - holes.mean(), atol=1e-6)
    assert s_on["cameras"][0]["coverage"] > s_off["cameras"][0]["coverage"] + 0.005


@pytest.mark.parametrize("command", ["render", "generate", "track"])
def test_the_flag_is_on_the_command_line(command):
    import typer

    from gsdit.cli.app import app
    from gsdit.depth import DEFAULT_DEPTH_MODEL

    params = {p.name: p for p in typer.main.get_command(app).commands[command].params}
    flag = params["complete_depth"]
    assert flag.opts == ["--complete-depth"] and flag.secondary_opts == ["--no-complete-depth"]
    assert flag.default is True and "neighbours" in flag.help
    assert DEFAULT_DEPTH_MODEL in params["depth"].help


def offline(monkeypatch, tmp_path):
    """No hub: HF_HUB_OFFLINE=1 and an empty cache."""
    import huggingface_hub.constants as hc

    monkeypatch.setenv("HF_HUB_OFFLINE", "1")
    monkeypatch.setattr(hc, "HF_HUB_OFFLINE", True)
    monkeypatch.setenv("HF_HOME", str(tmp_path / "hf"))
    monkeypatch.setattr(hc, "HF_HUB_CACHE", str(tmp_path / "hf" / "hub"))


def test_no_depth_offline_is_one_line_before_any_output(holed_clip, tmp_path, capsys, monkeypatch):
    d, _ = holed_clip
    offline(monkeypatch, tmp_path)
    out = tmp_path / "X"
    code, _, err = run(["render", d / "clip.mp4", "-t", "arcball:left", "--out", out], capsys)
    assert code == 2
    errors = [line for line in err.splitlines() if line.startswith("error:")]
    assert len(errors) == 1 and "Traceback" not in err
    model = "depth-anything/Depth-Anything-V2-Small-hf"
    assert f"the default depth model {model} is not available offline" in errors[0]
    assert "--depth DIR" in errors[0] and "huggingface-cli download" in errors[0]
    assert not out.exists() and not any(p.name.startswith(".X") for p in tmp_path.iterdir())
    # A field from tracks needs no depth: no model is looked for (the error is about the tracks file).
    code, _, err = run(
        ["render", d / "clip.mp4", "-t", "static", "--field-from", "tracks", "--tracks", tmp_path / "t.npz"]
        + ["--out", out],
        capsys,
    )
    assert code == 2 and "default depth model" not in err


def test_no_depth_uses_the_default_model(holed_clip, tmp_path, capsys, monkeypatch):
    import gsdit.depth.models as models

    d, _ = holed_clip
    offline(monkeypatch, tmp_path)
    tiny = tiny_depth_anything(tmp_path / "tiny_da")
    monkeypatch.setattr(models, "DEFAULT_DEPTH_MODEL", str(tiny))
    out = tmp_path / "out"
    code, _, err = run(["render", d / "clip.mp4", "-t", "arcball:left", "--out", out], capsys)
    assert code == 0, err
    assert "using the default depth model" in " ".join(err.split())  # the log line naming it
    s = summary(out)
    assert s["depth"] == {"completed_fraction": 0.0, "missing_fraction": 0.0}  # model depth is dense
    assert s["cameras"][0]["coverage"] > 0.5
    # `gsdit depth` without --model uses it too.
    code, _, err = run(["depth", d / "clip.mp4", "--out", tmp_path / "d.npy"], capsys)
    assert code == 0, err
    depth = np.load(tmp_path / "d.npy")
    assert depth.shape == (5, 48, 64) and np.all(depth > 0)
