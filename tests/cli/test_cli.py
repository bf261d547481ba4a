"""End to end: `gsdit demo`, `gsdit render` (files, edits, global mode) and clean failures."""

import json

import numpy as np
import pytest
from cli_run import run
from paths import DATA

from gsdit.io.video import read_video, write_video


def psnr(a, b):
    mse = np.mean((a.astype(np.float64) - b.astype(np.float64)) ** 2)
    return 10 * np.log10(255.0**2 / max(mse, 1e-12))


@pytest.fixture(scope="module")
def small_clip(tmp_path_factory):
    """A 9-frame 64x96 synthetic clip written as mp4 + depth npy, like a user's own files."""
    from gsdit.synth import make_scene, render_scene

    d = tmp_path_factory.mktemp("clip")
    scene = make_scene(seed=3, num_frames=9, height=64, width=96)
    r = render_scene(scene)
    write_video(d / "clip.mp4", r.rgb, fps=8, crf=12)
    np.save(d / "depth.npy", r.depth)
    masks = d / "masks"
    masks.mkdir()
    import cv2

    for t in range(9):
        cv2.imwrite(str(masks / f"{t:05d}.png"), np.where(r.ids[t] == 2, 255, 0).astype(np.uint8))
    return d, r


def test_demo_writes_nine_moving_cameras(tmp_path, capsys):
    out = tmp_path / "demo"
    code, stdout, err = run(["demo", "--out", out, "--frames", 9, "--size", "64x96"], capsys)
    assert code == 0, err
    cams = sorted(p for p in out.iterdir() if p.is_dir())
    assert len(cams) == 9
    for cam in cams:
        for name in ("guidance.mp4", "mask.mp4", "trajectory.json"):
            assert (cam / name).stat().st_size > 0
    for name in ("input.mp4", "contact_sheet.png", "cameras.png", "summary.json"):
        assert (out / name).stat().st_size > 0
    assert f"written to {out}" in stdout
    inp, _ = read_video(out / "input.mp4")
    left, _ = read_video(out / "arcball-left-30" / "guidance.mp4")
    right, _ = read_video(out / "arcball-right-30" / "guidance.mp4")
    assert left.shape == inp.shape == (9, 64, 96, 3)
    # Frame 0 of every arcball is the source camera: left and right agree there, and resemble the input
    # (up to splatting blur) far better than at the middle frame, where the cameras are 60° apart.
    assert psnr(left[0], right[0]) > 33  # H.264 codes the two videos differently
    assert psnr(left[4], right[4]) < psnr(left[0], right[0]) - 15
    assert psnr(left[0], inp[0]) > psnr(left[4], inp[4]) + 3
    summary = json.loads((out / "summary.json").read_text())
    assert len(summary["cameras"]) == 9 and all(c["coverage"] > 0.5 for c in summary["cameras"])
    traj = json.loads((out / "dolly-zoom-0.4" / "trajectory.json").read_text())
    assert traj["format"] == "gsdit-trajectory" and len(traj["frames"]) == 9


def test_render_user_clip_with_depth_file_and_edit(small_clip, tmp_path, capsys):
    d, r = small_clip
    out = tmp_path / "out"
    argv = ["render", d / "clip.mp4", "--depth", d / "depth.npy", "-t", "static", "-t", "zoom:1.5"]
    argv += ["--out", out, "--fov", 60, "--save-field", "--ply"]
    code, _, err = run(argv, capsys)
    assert code == 0, err
    static, _ = read_video(out / "static" / "guidance.mp4")
    zoom, _ = read_video(out / "zoom-1.5" / "guidance.mp4")
    # The static camera re-renders the input, up to splatting blur (at 64x96 the textures are at the
    # pixel scale) and video coding; the zoom leaves it.
    p_static = np.mean([psnr(static[t], r.rgb[t]) for t in range(9)])
    assert p_static > 18
    assert p_static > np.mean([psnr(zoom[t], r.rgb[t]) for t in range(5, 9)]) + 3
    assert psnr(zoom[0], static[0]) > 30  # zoom starts at the source focal length
    assert (out / "field.npz").exists() and (out / "field_t0.ply").exists()
    # An object edit moves the masked object and leaves the rest.
    out2 = tmp_path / "edit"
    argv = ["render", d / "clip.mp4", "--depth", d / "depth.npy", "-t", "static", "--out", out2]
    argv += ["--edit-mask", d / "masks", "--edit-translate", "0.3,0,0"]
    code, _, err = run(argv, capsys)
    assert code == 0, err
    edited, _ = read_video(out2 / "static" / "guidance.mp4")
    obj = r.ids[8] == 2
    assert obj.any()
    diff = np.abs(edited[8].astype(int) - static[8].astype(int)).mean(-1)
    assert diff[obj].mean() > 10 * max(diff[r.ids[8] == 1].mean(), 0.5)
    assert np.abs(edited[0].astype(int) - static[0].astype(int)).mean() < 2  # ramp starts at zero


def test_bad_inputs_fail_cleanly(small_clip, tmp_path, capsys):
    d, r = small_clip
    out = tmp_path / "out"
    code, _, err = run(
        ["render", d / "missing.mp4", "--depth", d / "depth.npy", "-t", "static", "--out", out], capsys
    )
    assert code == 2 and "missing.mp4" in err and len(err.strip().splitlines()) == 1
    np.save(tmp_path / "short.npy", r.depth[:4])
    code, _, err = run(
        ["render", d / "clip.mp4", "--depth", tmp_path / "short.npy", "-t", "static", "--out", out], capsys
    )
    assert code == 2 and "short.npy" in err
    bad = {
        "format": "gsdit-trajectory",
        "version": 1,
        "mode": "relative",
        "frames": [{"c2w": np.eye(4).tolist()} for _ in range(9)],
    }
    bad["frames"][3]["c2w"][0][3] = float("nan")
    (tmp_path / "nan.json").write_text(json.dumps(bad).replace("NaN", "NaN"))
    code, _, err = run(
        ["render", d / "clip.mp4", "--depth", d / "depth.npy", "-t", tmp_path / "nan.json", "--out", out],
        capsys,
    )
    assert code == 2 and "nan.json" in err
    code, _, err = run(
        ["render", d / "clip.mp4", "--depth", d / "depth.npy", "-t", "spiral:3", "--out", out], capsys
    )
    assert code == 2 and "spiral" in err
    assert not out.exists()
    assert not any(p.name.startswith(".out") for p in tmp_path.iterdir())


@pytest.mark.skipif(not (DATA / "rgbd-7scenes").exists(), reason="../shared/data/rgbd-7scenes not present")
def test_render_rgbd_global_mode(tmp_path, capsys):
    out = tmp_path / "rgbd"
    argv = ["render", DATA / "rgbd-7scenes", "--frames", 4, "--stride", 5, "--static-frame", 0]
    argv += ["-t", "input", "--out", out]
    code, _, err = run(argv, capsys)
    assert code == 0, err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["cameras"][0]["mode"] == "global" and summary["cameras"][0]["coverage"] > 0.8
    traj = json.loads((out / "input" / "trajectory.json").read_text())
    assert traj["mode"] == "global"


@pytest.mark.skipif(not (DATA / "davis2016").exists(), reason="../shared/data/davis2016 not present")
def test_render_davis_clip_with_a_depth_file(tmp_path, capsys):
    """A real DAVIS clip with a depth file at the source resolution (registered through the same crop)."""
    frames_dir = DATA / "davis2016" / "camel" / "frames"
    H0, W0 = 480, 854
    ii = np.arange(H0, dtype=np.float32)[:, None]
    depth = np.broadcast_to(1.5 + 4.0 * (1 - ii / H0), (6, H0, W0)).astype(np.float32)  # ground-like ramp
    np.save(tmp_path / "camel_depth.npy", depth)
    out = tmp_path / "camel"
    argv = ["render", frames_dir, "--depth", tmp_path / "camel_depth.npy", "--frames", 6, "--size", "160x256"]
    argv += ["-t", "arcball:left:10", "-t", "static", "--out", out]
    code, _, err = run(argv, capsys)
    assert code == 0, err
    inp, fps = read_video(out / "input.mp4")
    assert inp.shape == (6, 160, 256, 3) and fps == pytest.approx(24)
    static, _ = read_video(out / "static" / "guidance.mp4")
    assert psnr(static[3], inp[3]) > 22  # real footage is smoother than our synthetic textures
    summary = json.loads((out / "summary.json").read_text())
    assert summary["clip"]["K"][0][2] == pytest.approx(128.0, abs=0.5)


def test_depth_command_with_a_tiny_model(tmp_path, capsys):
    """`gsdit depth` runs a transformers depth model saved locally (tiny, random) and writes metres."""
    from transformers import DPTConfig, DPTForDepthEstimation, DPTImageProcessor

    cfg = DPTConfig(
        hidden_size=32,
        num_hidden_layers=4,
        num_attention_heads=2,
        intermediate_size=37,
        image_size=32,
        patch_size=8,
        backbone_out_indices=[0, 1, 2, 3],
        neck_hidden_sizes=[8, 8, 8, 8],
        fusion_hidden_size=8,
        head_in_index=-1,
    )
    DPTForDepthEstimation(cfg).eval().save_pretrained(tmp_path / "dpt")
    DPTImageProcessor(size={"height": 32, "width": 32}, keep_aspect_ratio=False).save_pretrained(
        tmp_path / "dpt"
    )
    frames = np.random.default_rng(0).integers(0, 255, (3, 24, 40, 3), dtype=np.uint8)
    write_video(tmp_path / "v.mp4", frames, fps=10)
    code, _, err = run(
        ["depth", tmp_path / "v.mp4", "--model", tmp_path / "dpt", "--out", tmp_path / "d.npz"], capsys
    )
    assert code == 0, err
    d = np.load(tmp_path / "d.npz")["depth"]
    assert d.shape == (3, 24, 40) and np.all(np.isfinite(d)) and np.all(d > 0)
    assert np.median(d[0]) == pytest.approx(2.0, rel=1e-3)  # the documented scale policy
    code, _, err = run(
        ["depth", tmp_path / "v.mp4", "--model", tmp_path / "nomodel", "--out", tmp_path / "x.npz"], capsys
    )
    assert code == 2 and not (tmp_path / "x.npz").exists()


def test_generate_end_to_end_with_a_tiny_gsdit(small_clip, tmp_path, capsys):
    """`gsdit generate` chains field → render → GS-DiT (tiny random weights: the output is noise)."""
    from gsdit.dit.tiny import save_tiny_gsdit

    d, r = small_clip
    dit = save_tiny_gsdit(tmp_path / "tiny_dit")
    out = tmp_path / "gen"
    base = ["generate", d / "clip.mp4", "--depth", d / "depth.npy", "--size", "64x96", "-t", "static"]
    base += ["-t", "orbit:left:10"]
    code, _, err = run([*base, "--dit", dit, "--steps", 2, "--out", out], capsys)
    assert code == 0, err
    for cam in ("static", "orbit-left-10"):
        gen, _ = read_video(out / cam / "generated.mp4")
        assert gen.shape == (9, 64, 96, 3)
    assert (out / "generated_contact_sheet.png").exists()
    # No weights: a one-line error naming the option, before any rendering.
    out2 = tmp_path / "gen2"
    code, _, err = run([*base, "--dit", tmp_path / "nothing", "--out", out2], capsys)
    assert code == 2 and "nothing" in err and not out2.exists()
    code, _, err = run([*base[:2], "--depth", d / "depth.npy", "-t", "static", "--out", out2], capsys)
    assert code == 2 and "--dit" in err and not out2.exists()
    # Any frame count: the guidance is padded to 8k+1 frames for the VAE and the output trimmed to the clip.
    code, _, err = run([*base, "--dit", dit, "--steps", 1, "--frames", 7, "--out", out2], capsys)
    assert code == 0, err
    gen, _ = read_video(out2 / "static" / "generated.mp4")
    assert gen.shape == (7, 64, 96, 3)


def test_train_dit_command_runs_a_tiny_preset(tmp_path, capsys):
    argv = ["train", "dit", "--config", "tiny-cpu", "--set", f"output_dir={tmp_path}", "--set", "run_name=t"]
    argv += ["--set", "max_train_steps=3", "--set", "final_sample=false"]
    code, stdout, err = run(argv, capsys)
    assert code == 0, err
    rows = (tmp_path / "t" / "logs" / "train_log.csv").read_text().strip().splitlines()
    assert len(rows) >= 4 and (tmp_path / "t" / "loss_curve.png").exists()
    code, _, err = run(["train", "dit", "--config", "nope"], capsys)
    assert code == 2 and "nope" in err


def test_set_overrides_are_parsed_once_for_every_training_command():
    from gsdit.errors import InputError
    from gsdit.utils.overrides import parse_overrides

    items = ["steps=12", " crop_sizes = [128, 256]", 'model={"depth_init": "reference"}', "data=/a=b"]
    items.append("x=abc")
    assert parse_overrides(items, json_values=True) == {
        "steps": 12,
        "crop_sizes": [128, 256],
        "model": {"depth_init": "reference"},
        "data": "/a=b",  # split at the first '='
        "x": "abc",  # not JSON: stays a string
    }
    assert parse_overrides(["steps=12"]) == {"steps": "12"}  # strings for configs that parse them
    with pytest.raises(InputError, match="--set expects FIELD=VALUE, got 'steps'"):
        parse_overrides(["steps"])
