"""Smoke test of benchmarks/dit_steps.py with a tiny random GS-DiT: one evaluation per sampler setting,
gathered into one table whose rows are the runs' own summaries."""

from __future__ import annotations

import json

import pytest
from paths import load_benchmark


def _bench():
    return load_benchmark("dit_steps")


def test_dit_steps_bench_gathers_one_evaluation_per_setting(tmp_path):
    from gsdit.dit.tiny import save_tiny_gsdit

    mod = _bench()
    dit = save_tiny_gsdit(tmp_path / "dit")
    out = tmp_path / "sweep"
    argv = ["--dit", str(dit), "--settings", "1:1,2:1", "--videos", "1", "--directions", "left"]
    mod.main([*argv, "--size", "32x32", "--frames", "9", "--out", str(out)])
    doc = json.loads(out.with_suffix(".json").read_text())
    assert [(r["steps"], r["guidance_scale"]) for r in doc["rows"]] == [(1, 1.0), (2, 1.0)]
    for r in doc["rows"]:
        run = json.loads((out / "runs" / f"s{r['steps']}_g1.json").read_text())
        assert r["generated"]["psnr_hole"] == run["summary"]["generated"]["mean_over_frames"]["psnr_hole"]
        assert "--steps " + str(r["steps"]) in r["command"]
    assert (
        doc["sampler_independent"]["telea"]["psnr_hole"] > doc["sampler_independent"]["guidance"]["psnr_hole"]
    )
    assert (
        out.with_suffix(".png").stat().st_size > 0
        and "| GS-DiT | 2 | 1 |" in out.with_suffix(".md").read_text()
    )


@pytest.mark.parametrize("bad", ["x:1", "0:1", "5:-1"])
def test_dit_steps_bench_refuses_bad_settings(bad):
    with pytest.raises(SystemExit, match="--settings"):
        _bench().parse_settings(bad)
