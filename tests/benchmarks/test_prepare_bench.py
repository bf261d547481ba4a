"""benchmarks/prepare.py without running Ray: the scaling efficiency and the report it writes."""

from __future__ import annotations

import pytest
from paths import load_benchmark


@pytest.fixture(scope="module")
def bench():
    return load_benchmark("prepare")


def _run(cpus, rate, steady, track):
    stage = {"clips": 4, "seconds": 4 * track, "seconds_per_clip": track, "clips_per_s": 1 / track}
    return {
        "cpus": cpus,
        "pipeline_s": 4 / rate,
        "clips_per_s": rate,
        "steady_clips_per_s": steady,
        "ray_start_s": 3.0,
        "stages": {"decode": stage, "track": stage},
    }


def test_efficiency_and_report(bench, tmp_path):
    runs = [_run(1, 0.5, 1.0, 2.0), _run(2, 0.8, 1.5, 2.1)]
    assert bench._efficiency(runs, "clips_per_s") == {"1": 1.0, "2": 0.8}  # 0.8 / (2 · 0.5)
    assert bench._efficiency(runs, "steady_clips_per_s") == {"1": 1.0, "2": 0.75}
    doc = {
        "command": "x",
        "date": "d",
        "commit": "c",
        "machine": "m",
        "loadavg_start": [1.0, 1.0, 1.0],
        "loadavg_end": [1.0, 1.0, 1.0],
        "clips": 4,
        "frames": 9,
        "size": [32, 48],
        "runs": runs,
        "efficiency": bench._efficiency(runs, "clips_per_s"),
        "steady_efficiency": bench._efficiency(runs, "steady_clips_per_s"),
    }
    bench.render(doc, tmp_path)
    md = (tmp_path / "prepare.md").read_text()
    assert "| 2 | 5.0 | 0.800 | 0.8 | 1.500 | 0.75 | 3.0 |" in md and "| 2 | 2.100 | 2.100 |" in md
    assert "superlinear" not in md and (tmp_path / "prepare.png").stat().st_size > 1000
