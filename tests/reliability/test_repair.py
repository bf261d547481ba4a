"""Reliability of ``gsdit eval novel-view --dit`` (the repair evaluation): every bad option is refused in one
line (exit 2) before a scene is rendered or a weight is loaded, and nothing is written.

The cases that need a checkpoint use a fake one (``gsdit.json`` and ``transformer/config.json`` only): it
could not be loaded, so a refusal proves the check ran before loading. All cases are new with this command
("(new)")."""

from __future__ import annotations

import json

import pytest
from harness import assert_refused

BASE = ["eval", "novel-view", "--data", "synth", "--videos", "1"]
SHAPE = ["--size", "32x48", "--frames", "9"]


def _fake_dit(root, sample_height: int = 4, sample_width: int = 6, sample_frames: int = 9):
    d = root / "fake-dit"
    (d / "transformer").mkdir(parents=True)
    (d / "gsdit.json").write_text(json.dumps({"format": "gsdit-dit", "version": 1, "base_in_channels": 4,
                                              "guidance_channels": 4}))  # fmt: skip
    cfg = {"sample_height": sample_height, "sample_width": sample_width, "sample_frames": sample_frames}
    (d / "transformer" / "config.json").write_text(json.dumps(cfg))
    return d


@pytest.mark.parametrize(
    "argv, needles",
    [
        (["--dit", "none"], ("--dit none", "--size")),  # no shape without a DiT
        (["--dit", "none", "--size", "32x48"], ("--frames",)),
        (["--dit", "none", "--size", "30x48", "--frames", "9"], ("--size", "16")),
        (["--dit", "none", "--size", "32x48", "--frames", "10"], ("--frames", "8k+1")),
        (["--dit", "none", "--size", "big", "--frames", "9"], ("--size", "HEIGHTxWIDTH")),
        (["--dit", "none", *SHAPE, "--directions", "sideways"], ("--directions", "sideways")),
        (["--dit", "none", *SHAPE, "--telea-radius", "0"], ("--telea-radius",)),
        (["--dit", "none", *SHAPE, "--field", "mesh"], ("--field",)),
        (["--dit", "none", *SHAPE, "--degrees", "nan"], ("--degrees",)),
        (["--dit", "none", *SHAPE, "--references", "3,99"], ("--references",)),
        (["--dit", "none", *SHAPE, "--backend", "vulkan"], ("--backend",)),
        (["--dit", "no/such/folder"], ("--dit", "does not exist")),
        (["--steps", "2"], ("--steps", "--dit")),  # a repair option without --dit
        (["--telea-radius", "5"], ("--telea-radius", "--dit")),
        (["--size", "32x48"], ("--size", "one number")),  # HxW only with --dit
    ],
)
def test_option_repair_shapes_directions_field(tmp_path, capsys, argv, needles):
    """Shapes, directions, Telea radius, field options, a missing --dit path, repair options without --dit
    (new)."""
    assert_refused([*BASE, *argv], tmp_path, capsys, *needles)


def test_option_repair_videos_and_data(tmp_path, capsys):
    """--videos outside the held-out range; --dit with --data rgbd (new)."""
    assert_refused(
        ["eval", "novel-view", "--dit", "none", *SHAPE, "--videos", "0"], tmp_path, capsys, "--videos"
    )
    assert_refused(
        ["eval", "novel-view", "--data", "rgbd", "--dit", "none"], tmp_path, capsys, "--dit", "synth"
    )


@pytest.mark.parametrize(
    "argv, needles",
    [
        (["--steps", "0"], ("--steps",)),
        (["--guidance-scale", "nan"], ("--guidance-scale",)),
        (["--seed", "-1"], ("--seed",)),
        (["--dtype", "float8"], ("--dtype",)),
        (["--offload", "disk"], ("--offload",)),
        (["--offload", "model", "--device", "cpu"], ("--offload", "CUDA")),
        (["--device", "cuda:7"], ("--device",)),
        (["--frames", "12"], ("--frames", "8k+1")),
        (["--size", "40x48"], ("--size",)),
        (["--references", "0,12"], ("--references",)),  # frame 12 of the native 9
    ],
)
def test_option_repair_sampling_before_loading(tmp_path, capsys, argv, needles):
    """Sampling and model options, and explicit shapes, refused before the (unloadable) DiT is loaded
    (new)."""
    dit = _fake_dit(tmp_path)
    assert_refused([*BASE, "--dit", dit, *argv], tmp_path, capsys, *needles)


def test_option_repair_native_shape_before_loading(tmp_path, capsys):
    """A checkpoint whose native size is no multiple of 16 (latent 3 × 6 → 24 × 48), or whose frame count
    is not 8k+1, is refused naming the option that overrides it (new)."""
    dit = _fake_dit(tmp_path, sample_height=3)
    assert_refused([*BASE, "--dit", dit], tmp_path, capsys, "--size", "native")
    dit2 = _fake_dit(tmp_path / "b", sample_frames=12)
    assert_refused([*BASE, "--dit", dit2], tmp_path, capsys, "--frames", "native")


def test_output_repair_files_before_work(tmp_path, capsys):
    """--json whose markdown (NAME.md) would be the JSON itself; --json below a file; a --plot suffix that
    cannot be written (new)."""
    run = [*BASE, "--dit", "none", *SHAPE]
    assert_refused([*run, "--json", tmp_path / "r.md"], tmp_path, capsys, "markdown")
    (tmp_path / "file").write_text("x")
    assert_refused([*run, "--json", tmp_path / "file" / "r.json"], tmp_path, capsys, "--json", "file")
    assert_refused([*run, "--plot", tmp_path / "sheet.txt"], tmp_path, capsys, "--plot", "suffix")


@pytest.mark.parametrize(
    "extra, needle",
    [
        ({"latent_mean": [0, 0, 0, 0], "latent_std": [1, 1, 0, 1]}, "std > 0"),
        ({"latent_mean": [0, 0], "latent_std": [1, 1]}, "channels"),
        ({"latent_mean": [0, 0, 0, 0]}, "latent_std"),
    ],
)
def test_checkpoint_latent_norm_in_gsdit_json_checked(tmp_path, capsys, extra, needle):
    """A GS-DiT checkpoint's per-channel latent norm (gsdit.dit.latent_norm) with a zero std, the wrong
    channel count or a missing half is refused in one line naming gsdit.json (new)."""
    d = _fake_dit(tmp_path)
    doc = json.loads((d / "gsdit.json").read_text())
    (d / "gsdit.json").write_text(json.dumps({**doc, **extra}))
    assert_refused([*BASE, "--dit", d, *SHAPE], tmp_path, capsys, "gsdit.json", needle)


@pytest.mark.parametrize(
    "extra, needle",
    [({"sampling_steps": 0}, "sampling_steps"), ({"sampling_guidance_scale": -1}, "sampling")],
)
def test_checkpoint_sampling_recommendation_in_gsdit_json_checked(tmp_path, capsys, extra, needle):
    """A checkpoint's recommended sampler settings (gsdit.json) that no sampler takes are refused in one line
    naming gsdit.json (new)."""
    d = _fake_dit(tmp_path)
    doc = json.loads((d / "gsdit.json").read_text())
    (d / "gsdit.json").write_text(json.dumps({**doc, **extra}))
    assert_refused([*BASE, "--dit", d, *SHAPE], tmp_path, capsys, "gsdit.json", needle)
