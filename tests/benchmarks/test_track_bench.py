"""Smoke tests of benchmarks/track.py: the depth shifts, the shifted trackers, one memory measurement and a
tiny end-to-end run (synthetic data only, tiny random weights)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from paths import load_benchmark


@pytest.fixture(scope="module")
def bench():
    return load_benchmark("track")


TINY = dict(
    feature_dim=16,
    context_dim=8,
    hidden_dim=8,
    motion_dim=8,
    widths=(8, 8, 16),
    corr_levels=2,
    corr_radius=1,
    depth_levels=2,
    depth_radius=1,
    iters=2,
)


@pytest.fixture(scope="module")
def tiny_weights(tmp_path_factory):
    import torch

    from gsdit.tracking.model import D3DPT, D3DPTConfig
    from gsdit.tracking.weights import save_weights

    root = tmp_path_factory.mktemp("weights")
    torch.manual_seed(0)
    save_weights(D3DPT(D3DPTConfig(**TINY)), root / "d3dpt")
    save_weights(D3DPT(D3DPTConfig(variant="rgbd_raft", **TINY)), root / "rgbd")
    return {"d3dpt": str(root / "d3dpt"), "rgbd_raft": str(root / "rgbd")}


def _depth(seed: int = 0, T: int = 3, H: int = 40, W: int = 48) -> np.ndarray:
    rng = np.random.default_rng(seed)
    d = rng.uniform(1.0, 3.0, size=(T, H, W)).astype(np.float32)
    d[:, 5:9, 10:20] = 0.0  # holes
    d[:, H - 3, W - 4] = np.nan
    return d


def test_noisy_and_rescaled(bench):
    d = _depth()
    valid = np.isfinite(d) & (d > 0)
    assert bench.shift_depth(d, "clean") is d
    # Noisy: relative deviation ~ N(0, 0.05) per pixel, holes stay 0, a fixed draw per video.
    n = bench.shift_depth(d, "noisy")
    rel = n[valid] / d[valid] - 1.0
    assert abs(rel.std() - 0.05) < 0.004 and abs(rel.mean()) < 0.003
    assert np.all(n[~valid] == 0) and n.dtype == np.float32
    np.testing.assert_array_equal(n, bench.shift_depth(d.copy(), "noisy"))
    assert not np.array_equal(n, bench.shift_depth(_depth(seed=1), "noisy"))
    # Rescaled: one factor per frame in 1.5 · [0.95, 1.05], not the same for every frame.
    r = bench.shift_depth(d, "rescaled")
    s_t = np.array([np.median(r[t][valid[t]] / d[t][valid[t]]) for t in range(len(d))])
    for t in range(len(d)):
        np.testing.assert_allclose(r[t][valid[t]] / d[t][valid[t]], s_t[t], rtol=1e-6)
    assert np.all((s_t >= 1.5 * 0.95) & (s_t <= 1.5 * 1.05)) and np.ptp(s_t) > 1e-4
    assert np.all(r[~valid] == 0)
    with pytest.raises(ValueError, match="condition"):
        bench.shift_depth(d, "foggy")


def test_blurred_is_normalised_over_valid_pixels(bench):
    # A constant depth with holes stays constant on the valid pixels (an unnormalised blur would sink
    # towards 0 beside the holes), and the holes stay holes.
    d = np.full((2, 40, 48), 2.0, np.float32)
    d[:, 15:20, 15:25] = 0.0
    b = bench.shift_depth(d, "blurred")
    np.testing.assert_allclose(b[d > 0], 2.0, rtol=1e-5)
    assert np.all(b[d == 0] == 0)
    # Interior pixels against an explicit normalised Gaussian sum (σ = 3 px, within each frame).
    d = _depth(T=2, H=48, W=56)
    valid = np.isfinite(d) & (d > 0)
    b = bench.shift_depth(d, "blurred")
    r = 12  # scipy truncates at 4σ
    yy, xx = np.mgrid[-r : r + 1, -r : r + 1]
    g = np.exp(-(xx**2 + yy**2) / (2 * 3.0**2))
    for t, i, j in [(0, 20, 25), (1, 14, 16), (1, 24, 30)]:
        win_d = np.where(valid[t], d[t], 0.0)[i - r : i + r + 1, j - r : j + r + 1]
        win_v = valid[t][i - r : i + r + 1, j - r : j + r + 1]
        ref = (g * win_d).sum() / (g * win_v).sum()
        assert math.isclose(float(b[t, i, j]), ref, rel_tol=1e-4), (t, i, j)


def test_shifted_methods_get_the_shifted_depth(bench, tiny_weights):
    from gsdit.errors import InputError
    from gsdit.tracking.api import available_methods, make_tracker
    from gsdit.tracking.predictor import D3DPTTracker

    names = bench.register_shifted_methods(tiny_weights)
    assert set(names) == {f"{v}@{c}" for v in tiny_weights for c in bench.CONDITIONS}
    assert set(names) <= set(available_methods())
    rng = np.random.default_rng(3)
    frames = rng.integers(0, 256, size=(3, 16, 24, 3), dtype=np.uint8)
    depth = _depth(T=3, H=16, W=24)
    K = np.array([[20.0, 0, 12], [0, 20.0, 8], [0, 0, 1]])
    tr = make_tracker("rgbd_raft@rescaled", frames, depth, K)
    assert isinstance(tr, D3DPTTracker) and tr.predictor.model.cfg.variant == "rgbd_raft"
    np.testing.assert_array_equal(tr.depth, bench.shift_depth(depth, "rescaled"))
    tracks = tr.track(0)
    assert tracks.xy.shape == (3, 16, 24, 2)
    with pytest.raises(InputError, match="needs depth"):
        make_tracker("d3dpt@noisy", frames, None, K)


def test_memory_measurement_in_a_subprocess(bench, tiny_weights, tmp_path):
    clip = bench._write_clip(tmp_path, 16, 24, (2, 3))
    assert "make_scene" in clip["clip"]
    base = {"frames": 3, "threads": 1, "clip": str(tmp_path)}
    m = bench.measure({**base, "method": "init", "mode": "full"})
    px = 3 * 16 * 24
    assert math.isclose(m["inputs_mb"], px * (3 + 4) / 2**20)  # uint8 RGB + float32 depth
    assert math.isclose(m["outputs_mb"], px * (8 + 4 + 1) / 2**20)  # xy, depth, visible
    assert m["peak_rss_mb"] >= m["rss_with_inputs_mb"] - 5 and m["runtime_rss_mb"] > 10
    assert m["size"] == [16, 24] and m["threads"] == 1 and m["seconds_per_frame"] >= 0
    s = bench.measure({**base, "method": "d3dpt", "mode": "stream", "weights": tiny_weights["d3dpt"]})
    assert s["outputs_mb"] == 0 and s["frames"] == 3 and s["peak_rss_mb"] > s["runtime_rss_mb"]


def test_end_to_end_synth_quick(bench, tiny_weights, tmp_path):
    out = tmp_path / "res"
    bench.main(
        [
            "--weights-d3dpt", tiny_weights["d3dpt"], "--weights-rgbd", tiny_weights["rgbd_raft"],
            "--data", "synth", "--videos", "1", "--quick", "--skip-memory", "--threads", "1",
            "--ablation-pair", "ref", tiny_weights["d3dpt"], tiny_weights["rgbd_raft"],
            "--out", str(out),
        ]
    )  # fmt: skip
    doc = json.loads((out / "track.json").read_text())
    assert set(doc["main"]) == {"synth"} and set(doc["main"]["synth"]) == set(bench.MAIN_METHODS)
    assert doc["datasets"]["rgbd"].startswith("not requested")
    assert doc["speed_memory"] == {"skipped": "--skip-memory"}
    assert len(doc["weights"]["d3dpt"]["safetensors_sha256"]) == 64
    assert set(doc["ablation"]) == {"shipped", "ref"}
    abl = doc["ablation"]["shipped"]["synth"]
    assert set(abl) == set(bench.VARIANTS) and all(set(c) == set(bench.CONDITIONS) for c in abl.values())
    assert abl["d3dpt"]["clean"] == doc["main"]["synth"]["d3dpt"]
    for s in [*doc["main"]["synth"].values(), *[x for c in abl.values() for x in c.values()]]:
        for g in ("tapvid", "tapvid3d"):
            assert all(0.0 <= v <= 1.0 for v in s[g].values())
    ref = doc["ablation"]["ref"]["synth"]
    assert all(set(c) == set(bench.CONDITIONS) for c in ref.values())
    assert doc["run_files"]["synth/d3dpt-ref@clean"].endswith("tracking-synth-d3dpt-ref-clean.json")
    # Same weights as the shipped pair here, so the same numbers (the runs are deterministic).
    assert ref["rgbd_raft"]["noisy"]["tapvid3d"] == abl["rgbd_raft"]["noisy"]["tapvid3d"]
    # Swapped weights are refused: each variant name must hold that architecture.
    from gsdit.errors import InputError

    with pytest.raises(InputError, match="variant"):
        bench.main([*"--data synth --videos 1 --quick --skip-memory --threads 1".split(),
                    "--ablation-pair", "bad", tiny_weights["rgbd_raft"], tiny_weights["d3dpt"],
                    "--out", str(tmp_path / "bad")])  # fmt: skip
    # The per-run reports are the protocol's, and the table shows them.
    rep = json.loads((out / doc["run_files"]["synth/d3dpt@noisy"]).read_text())
    assert rep["format"] == "gsdit-eval-tracking" and rep["method"] == "d3dpt@noisy"
    md = (out / "track.md").read_text()
    aj = 100 * doc["main"]["synth"]["dis"]["tapvid3d"]["average_jaccard"]
    assert f"| synth | dis | {aj:.1f} |" in md and "| shipped | synth | rgbd_raft | blurred |" in md
    assert "| ref | synth | d3dpt | noisy |" in md and "- ref / rgbd_raft (depth_init target)" in md
    assert (out / "track.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # Re-rendering from track.json gives the same table.
    (out / "track.md").unlink()
    bench.main(["--render-only", "--out", str(out)])
    assert (out / "track.md").read_text() == md
