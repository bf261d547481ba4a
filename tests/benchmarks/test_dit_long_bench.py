"""Smoke test of benchmarks/dit_long.py: a short synthetic clip through `gsdit generate` in windows, with the
tiny random pipeline (labelled, pass/fail not judged)."""

from __future__ import annotations

import json

from paths import load_benchmark


def test_dit_long_bench_writes_labelled_seam_results(tmp_path):
    mod = load_benchmark("dit_long")
    stem = tmp_path / "r" / "dit_long"
    assert mod.main(["--frames", "23", "--size", "32x48", "--steps", "1", "--out", str(stem)]) == 0
    doc = json.loads(stem.with_suffix(".json").read_text())
    assert doc["label"].startswith("TINY RANDOM")
    for mode in ("condition", "blend"):
        r = doc["modes"][mode]
        assert r["frames"] == 23 and r["window"] == 17 and r["passes"] is None
        assert r["windows"][0][0] == 0 and r["windows"][-1][1] == r["padded_frames"] == 25
        assert len(r["seams"]) == len(r["windows"]) - 1 and all(s["ratio"] > 0 for s in r["seams"])
    md = stem.with_suffix(".md").read_text()
    assert "TINY RANDOM" in md and "| condition | 17 / 5 |" in md
