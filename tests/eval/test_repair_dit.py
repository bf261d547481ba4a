"""The repair evaluation with a GS-DiT: ``gsdit eval novel-view --dit`` on the tiny random pipeline (its
output is noise, so these check the mechanics: the native size read from the checkpoint, all three methods
in one report, the contact sheet, and the generated video's scores against an independent generation)."""

from __future__ import annotations

import json
import shlex
from pathlib import Path

import numpy as np
import pytest
from cli_run import run
from PIL import Image

from gsdit.camera import ARCBALL_DIRECTIONS, arcball
from gsdit.dit.composite import keep_covered
from gsdit.dit.generate import generate_from_guidance
from gsdit.dit.pairs import _synth_caption
from gsdit.dit.tiny import TinySpec, save_tiny_gsdit
from gsdit.eval.image import psnr, ssim
from gsdit.eval.repair import eval_repair
from gsdit.field import from_depth, render_field
from gsdit.synth.dataset import sequence_scene
from gsdit.synth.raycast import render_scene

REPO = Path(__file__).resolve().parents[2]

F, H, W = 9, 32, 48  # the tiny checkpoint's native shape: 9 frames, latent 4 × 6 → 32 × 48 px


@pytest.fixture(scope="module")
def tiny_dit(tmp_path_factory):
    spec = TinySpec(num_layers=1, sample_height=H // 8, sample_width=W // 8, sample_frames=F)
    return save_tiny_gsdit(tmp_path_factory.mktemp("dit") / "tiny", spec)


def test_cli_writes_one_report_with_all_four_methods(tmp_path, tiny_dit, capsys):
    common = ["eval", "novel-view", "--data", "synth", "--videos", "1", "--directions", "left,up"]
    code, out, err = run([*common, "--dit", tiny_dit, "--steps", "1", "--json", tmp_path / "r.json"], capsys)
    assert code == 0, err
    doc = json.loads((tmp_path / "r.json").read_text())
    assert doc["methods"] == ["guidance", "telea", "generated", "kept"]
    p = doc["protocol"]
    assert (p["frames"], p["size"], p["native_size"]) == (F, [H, W], True)
    assert p["sampling"]["steps"] == 1 and len(doc["runs"]) == 2
    # the command names the checkpoint as written for committed results (relative to the repository when
    # the checkout's parent holds it, e.g. a clone in /tmp beside pytest's folders), the options verbatim
    args = shlex.split(doc["command"])
    given = Path(args[args.index("--dit") + 1]).expanduser()
    assert (given if given.is_absolute() else REPO / given).resolve() == Path(tiny_dit).resolve()
    assert f"--videos 1 --size {H}x{W} --frames {F} --directions left,up" in doc["command"]
    assert set(doc["acceptance"]["pass"]) == {
        "psnr_all",
        "psnr_hole",
        "psnr_covered",
        "ssim_hole_beats_telea",
    }
    assert set(doc["acceptance_kept"]["pass"]) == set(doc["acceptance"]["pass"])
    md = (tmp_path / "r.md").read_text()
    assert all(f"| {m} |" in md for m in ("guidance", "Telea (r = 3 px)", "GS-DiT", "GS-DiT, covered kept"))
    assert "GS-DiT, covered kept (--keep-covered), all pixels" in md
    assert doc["sheet"] == "r.png" and "![contact sheet](r.png)" in md
    sheet = Image.open(tmp_path / "r.png")
    assert "GS-DiT" in out and "wrote" in out
    # the same scenes without a DiT: the same guidance and Telea numbers, a sheet with 3 rows a run, not 5
    code, _, err = run(
        [*common, "--dit", "none", "--size", f"{H}x{W}", "--frames", F, "--json", tmp_path / "b.json"], capsys
    )
    assert code == 0, err
    base = json.loads((tmp_path / "b.json").read_text())
    assert base["methods"] == ["guidance", "telea"] and base["acceptance"] is None
    for m in ("guidance", "telea"):
        assert base["summary"][m] == doc["summary"][m]
    base_sheet = Image.open(tmp_path / "b.png")
    assert base_sheet.width == sheet.width and base_sheet.height < sheet.height


def test_generated_scores_match_an_independent_generation(tiny_dit):
    """Scene 0, direction 'up': guidance rendered from the depth field here, generated with the documented
    seed (0 + 8·0 + index of 'up') and the scene's caption, scored with gsdit.eval.image."""
    rep = eval_repair(tiny_dit, num_videos=1, directions="up", steps=1, guidance_scale=6.0, seed=0)
    scene, _ = sequence_scene(0, F, H, W)
    src = render_scene(scene)
    K = src.K[0]
    traj = arcball("up", F, 30.0)
    guidance = render_field(from_depth(src.rgb, src.depth, K), traj).rgb_uint8()
    truth = render_scene(scene, c2w=src.c2w @ traj.c2w, K=K, times=np.arange(F, dtype=np.float64)).rgb
    (gen,) = generate_from_guidance(
        [guidance], tiny_dit, prompt=_synth_caption(scene), num_inference_steps=1, guidance_scale=6.0,
        seed=ARCBALL_DIRECTIONS.index("up"),
    )  # fmt: skip
    run_ = rep.runs[0]
    assert run_["generator_seed"] == 2 and run_["prompt"] == _synth_caption(scene)
    scores = run_["methods"]["generated"]
    for t in range(F):
        assert scores["per_frame"]["psnr_all"][t] == pytest.approx(
            psnr(gen[t] / 255.0, truth[t] / 255.0), rel=1e-5
        )
    covered = render_field(from_depth(src.rgb, src.depth, K), traj).alpha[-1] >= 0.5
    last = scores["last_frame"]
    assert last["ssim_covered"] == pytest.approx(
        ssim(gen[-1] / 255.0, src.rgb[-1] / 255.0, covered), rel=1e-5
    )
    assert rep.protocol["sampling"]["dtype"] == "float32" and rep.acceptance is not None
    # "kept": the same generated frames with the guidance's covered pixels pasted back
    holes = render_field(from_depth(src.rgb, src.depth, K), traj).alpha < 0.5
    kept = keep_covered(gen, guidance, ~holes)
    for t in (0, F // 2, F - 1):
        assert run_["methods"]["kept"]["per_frame"]["psnr_all"][t] == pytest.approx(
            psnr(kept[t] / 255.0, truth[t] / 255.0), rel=1e-5
        )
