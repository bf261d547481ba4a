"""`gsdit demo --generate`: the demo's cameras repaired by a GS-DiT at its native size (a tiny random one
here, so only the wiring is checked), and `--keep-covered`'s paste-back of the render."""

import json

import numpy as np
from cli_run import run

from gsdit.io.video import read_video


def test_demo_generate_uses_the_dit_native_size_and_keeps_covered_pixels(tmp_path, capsys):
    from gsdit.dit.tiny import save_tiny_gsdit

    dit = save_tiny_gsdit(tmp_path / "dit")
    native = json.loads((dit / "transformer" / "config.json").read_text())
    out = tmp_path / "demo"
    code, _, err = run(
        ["demo", "--generate", "--dit", dit, "--steps", 1, "--keep-covered", "--out", out], capsys
    )
    assert code == 0, err
    T, H, W = native["sample_frames"], 8 * native["sample_height"], 8 * native["sample_width"]
    summary = json.loads((out / "summary.json").read_text())
    g = summary["generate"]
    assert len(g["cameras"]) == 9 and g["keep_covered"] is True and g["guidance_scale"] == 1.0
    assert g["prompt"].startswith("a room with a patterned floor")  # the scene caption, as in training
    for cam in ("arcball-left-30", "dolly-zoom-0.4"):
        gen, _ = read_video(out / cam / "generated.mp4")
        raw, _ = read_video(out / cam / "generated_raw.mp4")
        guide, _ = read_video(out / cam / "guidance.mp4")
        mask, _ = read_video(out / cam / "mask.mp4")
        assert gen.shape == raw.shape == guide.shape == (T, H, W, 3)
        # away from hole borders the written video is the render, in the holes GS-DiT's own frames
        # (both through lossy mp4 coding, hence the tolerance)
        covered = mask[..., 0] >= 128
        deep = covered.copy()
        deep[:, 1:-1, 1:-1] &= covered[:, :-2, 1:-1] & covered[:, 2:, 1:-1]
        deep[:, 1:-1, 1:-1] &= covered[:, 1:-1, :-2] & covered[:, 1:-1, 2:]
        d_guide = np.abs(gen.astype(int) - guide)[deep].mean()
        d_raw = np.abs(raw.astype(int) - guide)[deep].mean()
        assert d_guide < 8 and d_raw > 3 * d_guide
        assert f"{cam}/generated_raw.mp4" in summary["files"]


def test_the_default_dit_is_the_shipped_one_unless_gsdit_weights_says_otherwise(tmp_path, monkeypatch):
    from paths import REPO

    from gsdit.utils.weights import shipped_dit

    monkeypatch.delenv("GSDIT_WEIGHTS", raising=False)
    if (REPO / "weights" / "gsdit-dit-cpu-small" / "model_index.json").is_file():
        assert shipped_dit() == REPO / "weights" / "gsdit-dit-cpu-small"
    monkeypatch.setenv("GSDIT_WEIGHTS", str(tmp_path))
    assert shipped_dit() == tmp_path / "gsdit-dit-cpu-small"


def test_sampling_defaults_come_from_the_checkpoint_then_the_command(tmp_path):
    """``--steps`` / ``--guidance-scale`` left out: gsdit.json's ``sampling_steps`` /
    ``sampling_guidance_scale`` (what the model card recommends), else the command's own default; given,
    they win."""
    from gsdit.dit.checkpoint import read_meta, write_meta
    from gsdit.dit.tiny import save_tiny_gsdit
    from gsdit.pipeline.generate import check_generate_options, load_generator
    from gsdit.pipeline.options import GenerateOptions

    dit = save_tiny_gsdit(tmp_path / "dit")

    def resolved(**kw):
        gen = GenerateOptions(dit=str(dit), device="cpu", **kw)
        got, *_ = load_generator(gen, check_generate_options(gen), defaults=(25, 1.0))
        return got.steps, got.guidance_scale

    assert resolved() == (25, 1.0)  # no recommendation: the caller's defaults
    meta = read_meta(dit)
    meta.sampling_steps, meta.sampling_guidance_scale = 1, 3.0
    write_meta(dit, meta)
    assert resolved() == (1, 3.0)
    assert resolved(steps=4) == (4, 3.0) and resolved(guidance_scale=1.0) == (1, 1.0)
