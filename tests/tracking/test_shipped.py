"""The shipped D3D-PT weights: strict loading and a small end-to-end track that must beat ``init``."""

from __future__ import annotations

import json

import numpy as np
import pytest
from paths import REPO

from gsdit.eval.tracking_runner import evaluate_video
from gsdit.eval.videos import synth_videos
from gsdit.tracking.predictor import default_weights
from gsdit.tracking.weights import load_weights, weight_paths

WEIGHTS = default_weights()


def _shipped() -> None:
    st, js = weight_paths(WEIGHTS)
    if not (st.is_file() and js.is_file()):
        pytest.fail(f"shipped weights missing: {st}")


def test_shipped_weights_load_strictly():
    _shipped()
    st, js = weight_paths(WEIGHTS)
    assert st.stat().st_size <= 30 * 2**20  # small enough for git (the 30 MB limit)
    model = load_weights(WEIGHTS)
    doc = json.loads(js.read_text())
    assert doc["config"]["variant"] == "d3dpt"
    assert doc["meta"]["steps"] > 0
    n = sum(p.numel() for p in model.parameters())
    assert n == sum(v.numel() for v in model.state_dict().values())
    # The model card next to the weights names the command that produced them.
    card = st.parent / "README.md"
    assert card.is_file() and "gsdit train tracker" in card.read_text()


def test_shipped_weights_track_beats_init():
    """Held-out synthetic video (seed 0, never in training), 8 frames at the benchmark's 256²: D3D-PT vs
    zero motion. (At 128² the median-scaled 3D-AJ collapses for every tracker — dis 0.19 against 0.60
    unscaled: the TAPVid-3D median scale comes out 4 % off (0.957 for dis), since nearest-pixel depth on
    far slanted surfaces is biased at that resolution, and a 4 % rescale exceeds the 3D radii — so the test
    stays at the benchmark size.)"""
    _shipped()
    video = next(iter(synth_videos((0,), frames=8, size=256, num_queries=256)))
    scores = {m: evaluate_video(video, m) for m in ("init", "d3dpt")}
    for group, key in (
        ("tapvid", "average_jaccard"),
        ("tapvid3d", "average_jaccard"),
        ("tapvid3d_unscaled", "average_jaccard"),
    ):
        d, i = scores["d3dpt"].metrics[group][key], scores["init"].metrics[group][key]
        assert np.isfinite(d) and d > i + 0.1, (group, d, i)


def test_shipped_weights_bfloat16_autocast_agrees():
    """The GPU path runs the network under bfloat16 autocast; on CPU autocast it must agree with float32."""
    import torch

    from gsdit.tracking.predictor import D3DPTPredictor

    _shipped()
    video = next(iter(synth_videos((1,), frames=4, size=64, num_queries=16)))
    model = load_weights(WEIGHTS)
    a = D3DPTPredictor(model, device="cpu", dtype=torch.bfloat16).track(video.frames, video.depth, video.K)
    b = D3DPTPredictor(model, device="cpu").track(video.frames, video.depth, video.K)
    err = np.abs(a.xy - b.xy)
    assert np.median(err) < 0.05 and err.max() < 2.0
    assert (a.visible == b.visible).mean() > 0.98
    rel = np.abs(a.depth - b.depth) / b.depth
    assert np.median(rel) < 0.01


def test_default_weights_search_order(tmp_path, monkeypatch):
    """$GSDIT_WEIGHTS wins, else the first folder holding the weights (repository, then share/)."""
    from gsdit.tracking import predictor

    repo, installed = tmp_path / "repo", tmp_path / "share"
    installed.mkdir()
    (installed / "d3dpt-cpu-small.safetensors").write_bytes(b"")
    monkeypatch.setattr(predictor, "_weight_dirs", lambda: [repo, installed])
    monkeypatch.delenv("GSDIT_WEIGHTS", raising=False)
    assert predictor.default_weights() == installed / "d3dpt-cpu-small"
    assert predictor.default_weights("other") == repo / "other"  # nowhere: the first, for the error
    repo.mkdir()
    (repo / "d3dpt-cpu-small.safetensors").write_bytes(b"")
    assert predictor.default_weights() == repo / "d3dpt-cpu-small"
    monkeypatch.setenv("GSDIT_WEIGHTS", str(tmp_path / "env"))
    assert predictor.default_weights() == tmp_path / "env" / "d3dpt-cpu-small"


def test_wheel_ships_the_default_weights(tmp_path):
    """A wheel (non-editable install) carries the default weights where default_weights() looks."""
    import hashlib
    import shutil
    import subprocess
    import sys
    import zipfile

    pytest.importorskip("setuptools")
    root = REPO
    # Build from a copy: an in-tree build would leave build/ in the checkout.
    src = tmp_path / "src"
    skip = shutil.ignore_patterns(".*", "build", "dist", "outputs", "runs", "*.egg-info", "__pycache__")
    shutil.copytree(root, src, ignore=skip)
    cmd = [sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "--no-build-isolation", str(src)]
    res = subprocess.run([*cmd, "-w", str(tmp_path)], capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    (whl,) = tmp_path.glob("gsdit-*.whl")
    with zipfile.ZipFile(whl) as z:
        names = {n.split(".data/data/", 1)[-1]: n for n in z.namelist() if ".data/data/" in n}
        for f in ("d3dpt-cpu-small.safetensors", "d3dpt-cpu-small.json", "README.md"):
            member = names[f"share/gsdit/weights/{f}"]
            shipped = (root / "weights" / f).read_bytes()
            assert hashlib.sha256(z.read(member)).digest() == hashlib.sha256(shipped).digest()


@pytest.mark.parametrize(
    "name, variant, depth_init",
    [
        ("d3dpt-cpu-small", "d3dpt", "target"),
        ("rgbd-raft-cpu-small", "rgbd_raft", "target"),
        ("d3dpt-refinit-cpu-small", "d3dpt", "reference"),
        ("rgbd-raft-refinit-cpu-small", "rgbd_raft", "reference"),
    ],
)
def test_every_shipped_pair_loads_as_its_model_card_says(name, variant, depth_init):

    root = REPO / "weights"
    model = load_weights(root / name)
    assert model.cfg.variant == variant and model.cfg.depth_init == depth_init
    doc = json.loads((root / f"{name}.json").read_text())
    assert doc["meta"]["steps"] == 1000
    assert f"`{name}.safetensors`" in (root / "README.md").read_text()
    assert (root / f"{name}.train_log.csv").is_file() and (root / f"{name}.loss_curve.png").is_file()
