"""D3D-PT training: the sequence loss, a tiny end-to-end run, resuming and config checks (CPU, seconds)."""

from __future__ import annotations

import csv
import json
import shutil

import numpy as np
import pytest
import torch
from scipy.ndimage import gaussian_filter

from gsdit.errors import InputError
from gsdit.synth.dataset import write_dataset
from gsdit.tracking.model import D3DPT, D3DPTConfig
from gsdit.tracking.train import TrainConfig, resolve_config, sequence_loss, train_tracker
from gsdit.tracking.weights import load_weights

TINY = dict(feature_dim=16, context_dim=16, hidden_dim=16, motion_dim=24, widths=(8, 8, 16), corr_levels=2)


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    root = tmp_path_factory.mktemp("d3dpt-data") / "synth"
    rep = write_dataset(root, num=4, frames=5, height=48, width=48, workers=1)
    assert rep.written == 4 and not rep.failed
    return root


def _cfg(data, out, **kw) -> TrainConfig:
    opts = dict(
        data=str(data),
        out=str(out),
        model=TINY,
        crop=(32, 32),
        crop_sizes=(16, 32),  # multi-scale re-crops
        sequences_per_batch=1,
        targets=2,
        iters=2,
        steps=4,
        save_every=2,
        num_workers=0,
        threads=1,
        log_every=1,
    )
    return resolve_config("cpu-small", {**opts, **kw})


def _rows(path) -> list[dict]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


@pytest.fixture(scope="module")
def run(data, tmp_path_factory):
    """One uninterrupted 4-step run."""
    return train_tracker(_cfg(data, tmp_path_factory.mktemp("d3dpt-run") / "a"), progress=False)


def test_train_run_folder(run):
    assert json.loads((run / "config.json").read_text())["steps"] == 4
    rows = _rows(run / "train_log.csv")
    assert [int(r["step"]) for r in rows] == [1, 2, 3, 4]
    assert all(np.isfinite(float(r[k])) for r in rows for k in ("loss", "flow", "vis", "depth", "epe_vis"))
    assert (run / "loss_curve.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    ckpts = sorted(p.name for p in (run / "checkpoints").iterdir())
    assert ckpts == ["step-0000002", "step-0000004"]
    for c in ckpts:
        assert {p.name for p in (run / "checkpoints" / c).iterdir()} == {
            "model.safetensors",
            "optimizer.pt",
            "state.json",
        }
    assert json.loads((run / "checkpoints" / "step-0000004" / "state.json").read_text())["step"] == 4
    model = load_weights(run / "final")
    assert model.cfg == D3DPTConfig(variant="d3dpt", iters=2, **TINY)
    assert json.loads((run / "final.json").read_text())["meta"]["steps"] == 4
    # Training moved the weights away from the seeded initialisation.
    torch.manual_seed(0)
    init = D3DPT(model.cfg).state_dict()
    assert any(not torch.equal(init[k], v) for k, v in model.state_dict().items())


def test_train_resume_matches_uninterrupted_run(run, data, tmp_path):
    out = tmp_path / "b"
    shutil.copytree(run, out)
    cfg = _cfg(data, out)
    cfg_json = json.loads((run / "config.json").read_text())
    cfg_json["out"] = str(out)
    (out / "config.json").write_text(json.dumps(cfg_json))
    # Interrupt after step 2: the newest checkpoint is step 2 and there are no final weights yet.
    shutil.rmtree(out / "checkpoints" / "step-0000004")
    (out / "final.safetensors").unlink()
    (out / "final.json").unlink()
    train_tracker(cfg, progress=False)
    assert [int(r["step"]) for r in _rows(out / "train_log.csv")] == [1, 2, 3, 4]
    a, b = load_weights(run / "final").state_dict(), load_weights(out / "final").state_dict()
    assert a.keys() == b.keys()
    for k in a:  # same data order, augmentation draws, optimiser and schedule state: bit-identical
        assert torch.equal(a[k], b[k]), k
    la, lb = _rows(run / "train_log.csv"), _rows(out / "train_log.csv")
    assert [r["loss"] for r in la] == [r["loss"] for r in lb]


def test_train_rejects_changed_config_and_bad_options(run, data):
    with pytest.raises(InputError, match="another config"):
        train_tracker(_cfg(data, run, lr=1e-3), progress=False)
    with pytest.raises(InputError, match="unknown tracker preset 'huge'"):
        resolve_config("huge")
    with pytest.raises(InputError, match="unknown tracker training option 'learning_rate'"):
        resolve_config("cpu-small", {"learning_rate": 1.0})
    with pytest.raises(InputError, match="multiple of 8"):
        resolve_config("cpu-small", {"crop": (30, 32)})


def test_sequence_loss_is_gamma_weighted():
    B, H, W = 1, 4, 6
    cfg = TrainConfig(gamma=0.5, occluded_weight=0.25, vis_weight=2.0, depth_weight=3.0, max_flow_error=64.0)
    gt_xy = torch.zeros(B, H, W, 2)
    gt_vis = torch.ones(B, H, W, dtype=torch.bool)
    gt_vis[:, :, :2] = False  # 8 occluded, 16 visible pixels
    gt_depth = torch.full((B, H, W), 2.0)
    gt_depth[:, 0, 0] = 0.0  # no target depth there: ignored
    errs, derrs = [4.0, 2.0, 1.0], [0.3, 0.2, 0.1]
    outs = []
    for e, de in zip(errs, derrs, strict=True):
        xy = torch.zeros(B, H, W, 2)
        xy[..., 0] = e  # visible pixels: L1 error e
        xy[:, :, :2, 1] = -2 * e  # occluded pixels: L1 error 3e
        xy[:, -1, -1] = 1000.0  # one visible pixel far off: clipped at max_flow_error
        logd = torch.full((B, H, W), float(np.log(2.0)) + de)
        logd[:, 0, 0] = 50.0
        outs.append({"xy": xy, "logd": logd, "vis_logit": torch.zeros(B, H, W)})
    total, terms = sequence_loss(outs, gt_xy, gt_vis, gt_depth, cfg)
    want = 0.0
    for i, (e, de) in enumerate(zip(errs, derrs, strict=True)):
        l_flow = (15 * e + 64.0 + 0.25 * 8 * 3 * e) / (16 + 0.25 * 8)
        want += 0.5 ** (2 - i) * (l_flow + 2.0 * np.log(2.0) + 3.0 * de)
    assert abs(float(total) - want) < 1e-4
    assert abs(terms["flow"] - (15 * 1.0 + 64.0 + 6.0) / 18) < 1e-5
    assert abs(terms["vis"] - np.log(2.0)) < 1e-6 and abs(terms["depth"] - 0.1) < 1e-6
    assert abs(terms["vis_acc"] - 8 / 24) < 1e-6  # logit 0 reads as "occluded": right on the 8 occluded


def _texture(h: int, w: int) -> np.ndarray:  # [h, w, 3] float in [0, 1]
    x = gaussian_filter(np.random.default_rng(0).random((h, w, 3)), (1.5, 1.5, 0))
    return (x - x.min()) / (x.max() - x.min())


def test_sequence_loss_decreases_on_a_fixed_batch():
    H = W = 32
    big = _texture(H + 8, W + 8)
    ref = torch.tensor(big[4 : 4 + H, 4 : 4 + W], dtype=torch.float32).permute(2, 0, 1)[None]
    tgt = torch.tensor(big[2 : 2 + H, 1 : 1 + W], dtype=torch.float32).permute(2, 0, 1)[None]  # moved (3, 2)
    ys, xs = torch.meshgrid(torch.arange(H) + 0.5, torch.arange(W) + 0.5, indexing="ij")
    grid = torch.stack([xs, ys], -1)[None]
    gt_xy = grid + torch.tensor([3.0, 2.0])
    depth, gt_depth = torch.full((1, H, W), 2.0), torch.full((1, H, W), 2.5)
    gt_vis = torch.ones(1, H, W, dtype=torch.bool)
    cfg = TrainConfig(iters=2)
    torch.manual_seed(0)
    model = D3DPT(D3DPTConfig(iters=2, **TINY))
    opt = torch.optim.Adam(model.parameters(), lr=1e-3)
    losses = []
    for _ in range(15):
        ref_enc = model.encode_reference(ref, depth)
        outs = model(ref_enc, torch.zeros(1, dtype=torch.long), tgt, depth, grid, all_iters=True)
        loss, _ = sequence_loss(outs, gt_xy, gt_vis, gt_depth, cfg)
        opt.zero_grad()
        loss.backward()
        opt.step()
        losses.append(float(loss.detach()))
    # The untrained model returns the initialisation: L1 error 5 px, ℓ error log(1.25), BCE(σ(3), 1).
    first = 5.0 + 10.0 * np.log(1.25) + np.log1p(np.exp(-3.0))
    assert abs(losses[0] - (1 + cfg.gamma) * first) < 1e-3
    assert min(losses[-3:]) < 0.5 * losses[0]
