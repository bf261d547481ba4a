"""GS-DiT training pairs rendered from pseudo 4D Gaussian fields, and training on them."""

import json

import numpy as np
import pytest

from gsdit.core.seeds import DIT_PAIRS_BASE_SEED
from gsdit.dit.pair_files import read_coverage
from gsdit.dit.pairs import build_synth_pairs
from gsdit.dit.train import train_dit
from gsdit.errors import InputError
from gsdit.io.video import read_video


def test_synth_pairs_carry_frame0_content_along_exact_tracks(tmp_path):
    out = build_synth_pairs(tmp_path / "pairs", 1, frames=9, height=64, width=96)
    (pair,) = sorted(out.iterdir())
    assert pair.name == f"synth-{DIT_PAIRS_BASE_SEED:08d}"
    video, _ = read_video(pair / "video.mp4")
    guidance, _ = read_video(pair / "guidance.mp4")
    assert video.shape == guidance.shape == (9, 64, 96, 3)
    assert "moving" in (pair / "caption.txt").read_text()
    err = [np.abs(video[t].astype(float) - guidance[t].astype(float)).mean() for t in range(9)]
    # Frame 0 is the field's own frame; later frames show frame-0 content moved along the tracks, with
    # holes where new content appears: the guidance departs from the video over time, but stays close.
    assert err[0] < err[-1] and err[-1] < 60
    holes = [(guidance[t].max(-1) < 8).mean() for t in (0, 8)]
    assert holes[1] >= holes[0]
    # the render's coverage beside it: frame 0 whole, the record's hole fractions read from it
    cov = read_coverage(pair)
    rec = json.loads((pair / "pair.json").read_text())
    assert cov.shape == (9, 64, 96) and (cov[0] < 0.5).mean() == 0.0
    np.testing.assert_allclose(rec["hole_fraction"], (cov < 0.5).mean(axis=(1, 2)), atol=1e-12)
    assert rec["field"]["tracks"] == "exact" and rec["scene_seed"] == DIT_PAIRS_BASE_SEED
    # resumable: a second call keeps the finished pair
    mtime = (pair / "video.mp4").stat().st_mtime_ns
    build_synth_pairs(tmp_path / "pairs", 1, frames=9, height=64, width=96)
    assert (pair / "video.mp4").stat().st_mtime_ns == mtime
    with pytest.raises(InputError, match="held-out"):
        build_synth_pairs(tmp_path / "x", 2, frames=9, base_seed=0)


def test_train_tiny_dit_on_rendered_pairs(tmp_path):
    pairs = build_synth_pairs(tmp_path / "pairs", 2, frames=9, height=64, width=64)
    run = train_dit(
        "tiny-cpu",
        {
            "data_dir": str(pairs),
            "num_frames": 9,
            "height": 64,
            "width": 64,
            "max_train_steps": 2,
            "train_batch_size": 1,
            "gradient_accumulation_steps": 1,
            "output_dir": str(tmp_path),
            "run_name": "run",
            "final_sample": False,
        },
    )
    rows = (run / "logs" / "train_log.csv").read_text().strip().splitlines()
    assert len(rows) >= 3
    assert all(np.isfinite(float(r.split(",")[1])) for r in rows[1:])
