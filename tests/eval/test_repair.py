"""The repair evaluation: its scores against independent computations on hand-made videos, Telea's
inpainting, the report's averages and acceptance, and the protocol on a held-out scene (baseline only;
the GS-DiT path is in tests/eval/test_repair_dit.py)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from skimage.metrics import structural_similarity

from gsdit.errors import InputError
from gsdit.eval.novel_view import eval_novel_view
from gsdit.eval.repair import (
    TELEA_RADIUS,
    check_repair_options,
    eval_repair,
    native_shape,
    parse_directions,
    score_video,
    telea_inpaint,
)
from gsdit.eval.repair_report import ACCEPTANCE, RepairReport

T, H, W = 4, 32, 40
R = 5  # SSIM's border strip (window radius)


def _psnr(a: np.ndarray, b: np.ndarray) -> float:
    """10 log10(1 / MSE) written out, a and b already restricted to the pixels [N, 3]."""
    return 10.0 * math.log10(1.0 / float(np.mean((a.astype(np.float64) - b) ** 2)))


def _ssim_region(a: np.ndarray, b: np.ndarray, mask: np.ndarray) -> float:
    """scikit-image's SSIM map (Gaussian window), channels averaged, border cropped, mean over ``mask``."""
    _, s = structural_similarity(
        a, b, gaussian_weights=True, sigma=1.5, use_sample_covariance=False, data_range=1.0,
        channel_axis=-1, full=True,
    )  # fmt: skip
    return float(s.mean(axis=-1)[R:-R, R:-R][mask[R:-R, R:-R]].mean())


def _hand_made(seed: int = 0):
    """Truth [T, H, W, 3] float64, alpha [T, H, W] with a hole growing from none (frame 0), guidance =
    the truth with a little noise where covered and black in the hole. (Scores are computed in float32,
    hence the 1e-6 tolerances.)"""
    rng = np.random.default_rng(seed)
    truth = rng.random((T, H, W, 3))
    alpha = np.ones((T, H, W))
    for t in range(1, T):
        alpha[t, 8 : 8 + 4 * t, 10 : 10 + 5 * t] = 0.2  # below the 0.5 coverage threshold
    noisy = np.clip(truth + rng.normal(0, 0.02, truth.shape), 0, 1)
    guidance = np.where((alpha >= 0.5)[..., None], noisy, 0.0)
    return truth, alpha, guidance


def test_a_perfect_video_scores_inf_and_one_everywhere():
    truth, alpha, _ = _hand_made()
    s = score_video(truth, truth, alpha, truth[-1], lpips=False)
    m = s["mean_over_frames"]
    assert m["psnr_all"] == m["psnr_covered"] == m["psnr_hole"] == math.inf
    assert m["ssim_all"] == pytest.approx(1.0) and m["ssim_hole"] == pytest.approx(1.0)
    assert s["pooled"]["psnr_hole"] == math.inf
    assert math.isnan(s["per_frame"]["psnr_hole"][0])  # frame 0 has no hole pixel


def test_guidance_scores_match_an_independent_computation():
    truth, alpha, guidance = _hand_made()
    orig_last = np.clip(truth[-1] + 0.05, 0, 1)  # the last-frame protocol's own reference
    s = score_video(guidance, truth, alpha, orig_last, lpips=False)
    hole = alpha < 0.5
    for t in range(1, T):
        f = {k: v[t] for k, v in s["per_frame"].items()}
        assert f["psnr_hole"] == pytest.approx(
            _psnr(guidance[t][hole[t]], truth[t][hole[t]]), rel=1e-6, abs=1e-6
        )
        assert f["psnr_all"] == pytest.approx(_psnr(guidance[t].reshape(-1, 3), truth[t].reshape(-1, 3)))
        cov = ~hole[t]
        assert f["psnr_covered"] == pytest.approx(_psnr(guidance[t][cov], truth[t][cov]), rel=1e-6)
        assert f["ssim_hole"] == pytest.approx(
            _ssim_region(guidance[t], truth[t], hole[t]), rel=1e-6, abs=1e-6
        )
        assert f["ssim_covered"] == pytest.approx(
            _ssim_region(guidance[t], truth[t], ~hole[t]), rel=1e-6, abs=1e-6
        )
    # the mean over frames skips frame 0 (no hole); pooled PSNR is one MSE over every hole pixel
    want = np.mean([_psnr(guidance[t][hole[t]], truth[t][hole[t]]) for t in range(1, T)])
    assert s["mean_over_frames"]["psnr_hole"] == pytest.approx(want)
    assert s["pooled"]["psnr_hole"] == pytest.approx(_psnr(guidance[hole], truth[hole]))
    assert s["pooled"]["psnr_hole"] != pytest.approx(want)  # holes differ in size: not the same mean
    last = s["last_frame"]
    assert last["psnr_all"] == pytest.approx(_psnr(guidance[-1].reshape(-1, 3), orig_last.reshape(-1, 3)))
    assert last["psnr_hole"] == pytest.approx(_psnr(guidance[-1][hole[-1]], orig_last[hole[-1]]))
    assert last["lpips"] is None


def test_uint8_videos_are_scored_in_0_1():
    truth, alpha, guidance = _hand_made(1)
    q = (guidance * 255).round().astype(np.uint8)
    gt = (truth * 255).round().astype(np.uint8)
    s = score_video(q, gt, alpha, gt[-1], lpips=False)
    hole = alpha < 0.5
    want = _psnr(q[hole] / 255.0, gt[hole] / 255.0)
    assert s["pooled"]["psnr_hole"] == pytest.approx(want)


def test_telea_changes_only_hole_pixels_and_fills_smooth_holes():
    yy, xx = np.mgrid[0:H, 0:W]
    smooth = np.stack([4 * xx, 5 * yy, 2 * (xx + yy)], -1).astype(np.uint8)  # a linear ramp
    video = np.repeat(smooth[None], T, axis=0)
    holes = np.zeros((T, H, W), bool)
    holes[1, 10:16, 12:20] = True
    holes[2, 0:6, 30:40] = True  # at the border
    holed = np.where(holes[..., None], 0, video).astype(np.uint8)
    out = telea_inpaint(holed, holes, TELEA_RADIUS)
    assert out.dtype == np.uint8 and out.shape == video.shape
    assert np.array_equal(out[~holes], holed[~holes])  # covered pixels untouched
    assert np.array_equal(out[0], holed[0]) and np.array_equal(out[3], holed[3])  # no hole: copied
    err_black = np.abs(holed[holes].astype(int) - video[holes]).mean()
    err_telea = np.abs(out[holes].astype(int) - video[holes]).mean()
    assert err_telea < 0.15 * err_black  # the ramp is continued into the hole
    with pytest.raises(AssertionError):
        np.testing.assert_array_equal(out[holes], holed[holes])


def _runs():
    """Two hand-made runs with all three methods: 'generated' keeps the guidance where covered and is the
    truth with noise in the holes; 'telea' is grey in the holes."""
    runs = []
    for k, d in enumerate(("left", "up")):
        truth, alpha, guidance = _hand_made(k)
        hole = (alpha < 0.5)[..., None]
        rng = np.random.default_rng(10 + k)
        gen = np.where(hole, np.clip(truth + rng.normal(0, 0.05, truth.shape), 0, 1), guidance)
        tel = np.where(hole, 0.5, guidance)
        videos = {"guidance": guidance, "telea": tel, "generated": gen}
        scores = {m: score_video(v, truth, alpha, truth[-1], lpips=False) for m, v in videos.items()}
        for s in scores.values():
            s.pop("lpips_reason")
        cov = [float(c) for c in (alpha >= 0.5).mean(axis=(1, 2))]
        runs.append(
            {"name": f"synth-{k}", "seed": k, "direction": d, "coverage": cov,
             "hole_fraction": 1 - float(np.mean(cov)), "methods": scores}
        )  # fmt: skip
    return runs


def _protocol():
    return {
        "seeds": [0, 1], "frames": T, "size": [H, W], "native_size": False, "trajectory": "arcball:DIR:30",
        "degrees": 30.0, "directions": ["left", "up"], "field": "depth", "field_kind": "depth",
        "references": None, "tracks": None, "backend": "auto", "coverage_threshold": 0.5,
        "holes": "guidance alpha < 0.5", "telea": {"radius_px": 3, "method": "x", "mask": "holes"},
        "dit": "some/dit", "sampling": {"steps": 2, "guidance_scale": 6.0, "seed": 0, "generator_seed": "x",
        "prompt": "scene caption", "device": "cpu", "dtype": "float32", "offload": "none"},
        "per_frame_reference": "x", "last_frame_reference": "x", "ssim_mask": "x",
    }  # fmt: skip


def test_report_averages_acceptance_and_round_trip(tmp_path):
    runs = _runs()
    rep = RepairReport.build(_protocol(), ["guidance", "telea", "generated"], runs, "unavailable: x", {}, 1.0)
    for m in ("guidance", "telea", "generated"):
        for k in ("psnr_all", "psnr_hole", "ssim_hole"):
            want = np.mean([r["methods"][m]["mean_over_frames"][k] for r in runs])
            assert rep.summary[m]["mean_over_frames"][k] == pytest.approx(want)
        assert (
            rep.per_direction["up"][m]["psnr_hole"] == runs[1]["methods"][m]["mean_over_frames"]["psnr_hole"]
        )
        curve = rep.curves[m]["psnr_hole"]
        assert math.isnan(curve[0]) and curve[2] == pytest.approx(
            np.mean([r["methods"][m]["per_frame"]["psnr_hole"][2] for r in runs])
        )
    g, b, t = (rep.summary[m]["mean_over_frames"] for m in ("generated", "guidance", "telea"))
    a = rep.acceptance
    assert a["psnr_hole_gain_db"] == pytest.approx(g["psnr_hole"] - b["psnr_hole"])
    assert a["psnr_all_gain_db"] == pytest.approx(g["psnr_all"] - b["psnr_all"])
    assert a["ssim_hole_minus_telea"] == pytest.approx(g["ssim_hole"] - t["ssim_hole"])
    assert a["pass"]["psnr_hole"] == (g["psnr_hole"] - b["psnr_hole"] >= ACCEPTANCE["psnr_hole_gain_db"])
    assert a["psnr_covered_change_db"] == 0.0 and a["pass"]["psnr_covered"]  # the same covered pixels
    assert a["pass"]["psnr_all"] == (g["psnr_all"] - b["psnr_all"] >= 3.0)
    # JSON, markdown; a baseline-only report has no acceptance
    written = rep.write(tmp_path / "r.json")
    assert [p.name for p in written] == ["r.json", "r.md"]  # no sheet was built
    back = RepairReport.read(tmp_path / "r.json")
    assert back.summary["telea"]["mean_over_frames"]["psnr_hole"] == pytest.approx(t["psnr_hole"], rel=1e-5)
    assert back.runs[0]["methods"]["generated"]["per_frame"]["psnr_hole"][0] is None  # NaN is null in JSON
    doc = json.loads((tmp_path / "r.json").read_text())
    assert doc["format"] == "gsdit-eval-repair" and doc["command"].startswith("gsdit eval novel-view")
    md = (tmp_path / "r.md").read_text()
    assert "| GS-DiT |" in md and "| Telea (r = 3 px) |" in md and "hole pixels:" in md
    assert f"| GS-DiT | {g['psnr_all']:.2f} | {g['psnr_covered']:.2f} | {g['psnr_hole']:.2f} |" in md
    base = RepairReport.build(_protocol() | {"sampling": None, "dit": None}, ["guidance", "telea"], runs,
                              "x", {}, 1.0)  # fmt: skip
    assert base.acceptance is None and "--dit none" in base.command()


def test_options_and_native_shape():
    assert parse_directions(None) == parse_directions("all") and len(parse_directions(None)) == 8
    assert parse_directions("up,left") == ("up", "left")
    for bad in ("sideways", "left,left", ""):
        with pytest.raises(InputError, match="--directions"):
            parse_directions(bad)
    assert native_shape({"sample_frames": 49, "sample_height": 60, "sample_width": 90}) == (49, 480, 720)
    with pytest.raises(InputError, match="--size"):
        native_shape({"sample_frames": 49})
    with pytest.raises(InputError, match="--size HxW and --frames"):
        check_repair_options(None, size=(32, 48))
    with pytest.raises(InputError, match="--size"):
        check_repair_options(None, size=(30, 48), frames=9)
    with pytest.raises(InputError, match="--frames"):
        check_repair_options(None, size=(32, 48), frames=8)
    with pytest.raises(InputError, match="--telea-radius"):
        check_repair_options(None, size=(32, 48), frames=9, telea_radius=0)
    plan = check_repair_options(None, num_videos=2, size=(32, 48), frames=9, directions="up")
    assert plan.seeds == (0, 1) and plan.directions == ("up",) and plan.source is None


def test_baseline_protocol_on_a_held_out_scene():
    """Square frames, so the field-only novel-view protocol can be run beside it: same field, same
    coverage; Telea leaves covered pixels as the guidance has them; the arcball's last frame is the
    source camera, so its per-frame score is the last-frame protocol's."""
    S, F = 32, 9
    rep = eval_repair(None, num_videos=1, directions="left,up", size=(S, S), frames=F)
    nv = eval_novel_view("synth", num_videos=1, frames=F, size=S)
    assert rep.methods == ["guidance", "telea"] and len(rep.runs) == 2 and rep.acceptance is None
    for run in rep.runs:
        ref = next(r for r in nv.runs if r["direction"] == run["direction"])
        assert np.allclose(run["coverage"], [f["coverage"] for f in ref["per_frame"]])
        g, t = run["methods"]["guidance"], run["methods"]["telea"]
        # uint8 guidance against the float render: the same up to quantisation
        assert g["mean_over_frames"]["psnr_covered"] == pytest.approx(
            ref["mean_over_frames"]["psnr_covered"], abs=0.3
        )
        assert t["pooled"]["psnr_covered"] == g["pooled"]["psnr_covered"]
        assert t["pooled"]["psnr_hole"] > g["pooled"]["psnr_hole"]
        assert g["per_frame"]["psnr_all"][-1] == pytest.approx(g["last_frame"]["psnr_all"])
        assert run["hole_fraction"] > 0.05
    assert rep.sheet is not None and rep.sheet.dtype == np.uint8
