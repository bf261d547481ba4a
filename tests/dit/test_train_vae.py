"""The VAE trainer (gsdit.dit.train_vae): its data, a tiny run, resuming, the exported diffusers VAE, and the
shipped weights' held-out reconstruction."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest
import torch
from paths import REPO

from gsdit.core.seeds import DIT_PAIRS_BASE_SEED
from gsdit.dit.train_vae import VAL_OFFSET, VAETrainConfig, train_vae
from gsdit.dit.vae_data import eval_clip, hole_mask, render_clip, training_batch
from gsdit.dit.vae_model import build_vae
from gsdit.errors import InputError

SHIPPED = REPO / "weights" / "gsdit-vae-cpu-small"

# A toy VAE (3 blocks of 8 channels: x4 spatial, x4 temporal) on 9-frame 16x24 clips: seconds per run.
TINY = dict(
    batch=2,
    frames=9,
    size=(16, 24),
    crop=(16, 24),
    block_channels=(8, 8, 8),
    latent_channels=4,
    norm_groups=2,
    lr=3e-3,
    warmup_steps=0,
    hole_prob=0.5,
    val_num=1,
    val_every=100,
    eval_num=2,
    save_every=2,
    log_every=1,
    threads=1,
)


def _rows(run: Path) -> dict[int, dict]:
    with (run / "train_log.csv").open() as f:
        return {int(r["step"]): r for r in csv.DictReader(f)}


def _psnr(a: np.ndarray, b: np.ndarray) -> float:
    """Reference PSNR of two [-1, 1] arrays on the [0, 1] scale (a clamped), in dB."""
    a = (np.clip(a, -1, 1) + 1) / 2
    b = (b + 1) / 2
    return float(10 * np.log10(1.0 / np.mean((a.astype(np.float64) - b) ** 2)))


def test_training_samples_are_the_scene_renders_flipped_or_reversed():
    size = (16, 24)
    x = training_batch(0, DIT_PAIRS_BASE_SEED, 3, 2, 5, size, size, hole_prob=0.0)
    assert x.shape == (2, 3, 5, 16, 24) and x.dtype == np.float32
    for k in range(2):
        rgb = render_clip(DIT_PAIRS_BASE_SEED + 3 + k, 5, *size).astype(np.float32) / 127.5 - 1
        ref = rgb.transpose(3, 0, 1, 2)  # [3, T, H, W]
        variants = [ref, ref[:, :, :, ::-1], ref[:, ::-1], ref[:, ::-1, :, ::-1]]
        assert min(np.abs(x[k] - v).max() for v in variants) < 1e-6
    again = training_batch(0, DIT_PAIRS_BASE_SEED, 3, 2, 5, size, size, hole_prob=0.0)
    np.testing.assert_array_equal(x, again)  # a function of (seed, sample index)


def test_holes_are_black_and_grow():
    m = hole_mask(np.random.default_rng(3), 17, 64, 96)
    assert m.shape == (17, 64, 96) and m.any()
    clean, holed = eval_clip(7, 17, 64, 96), eval_clip(7, 17, 64, 96, holes=True)
    changed = np.any(holed != clean, axis=0)  # [T, H, W]
    assert changed.any()
    assert np.all(holed[:, changed] == -1.0)  # holes are black; everything else is the clean clip
    areas = [hole_mask(np.random.default_rng(s), 17, 64, 96).sum(axis=(1, 2)) for s in range(20)]
    assert sum(a[-1] >= a[0] for a in areas) >= 15  # holes mostly grow over the clip (new content enters)


def test_tiny_run_lowers_the_loss_and_exports_a_diffusers_vae(tmp_path):
    from diffusers import AutoencoderKLCogVideoX

    run = train_vae(VAETrainConfig(out=str(tmp_path / "run"), steps=12, **TINY), progress=False)
    rows = _rows(run)
    assert sorted(rows) == list(range(1, 13))
    first = np.mean([float(rows[s]["loss"]) for s in (1, 2, 3)])
    last = np.mean([float(rows[s]["loss"]) for s in (10, 11, 12)])
    assert last < 0.8 * first
    assert (run / "loss_curve.png").stat().st_size > 0
    vae = AutoencoderKLCogVideoX.from_pretrained(run / "vae").eval()
    assert (run / "vae" / "diffusion_pytorch_model.safetensors").is_file()
    x = torch.from_numpy(eval_clip(3, 17, 16, 24))[None]  # 17 frames: the chunked causal path
    with torch.no_grad():
        z = vae.encode(x).latent_dist.mode()
        y = vae.decode(z).sample
    assert tuple(z.shape) == (1, 4, 5, 4, 6) and tuple(y.shape) == tuple(x.shape)
    # The scaling factor makes the validation clips' latents unit-variance.
    val = torch.from_numpy(eval_clip(DIT_PAIRS_BASE_SEED + VAL_OFFSET, 17, 16, 24))[None]  # eval_frames
    with torch.no_grad():
        zv = vae.encode(val).latent_dist.mode()
    assert float(zv.std()) * vae.config.scaling_factor == pytest.approx(1.0, rel=1e-3)
    # eval.json: the held-out seeds' PSNR, recomputed here for one clip with an independent formula.
    ev = json.loads((run / "eval.json").read_text())
    assert [c["seed"] for c in ev["clips"]] == [0, 1] and ev["steps"] == 12
    assert ev["mean_psnr_db"] == pytest.approx(np.mean([c["psnr_db"] for c in ev["clips"]]), abs=2e-3)
    x0 = eval_clip(1, 17, 16, 24)
    with torch.no_grad():
        y0 = vae.decode(vae.encode(torch.from_numpy(x0)[None]).latent_dist.mode()).sample[0].numpy()
    assert _psnr(y0, x0) == pytest.approx(ev["clips"][1]["psnr_db"], abs=2e-3)


def test_resumed_run_gives_the_same_next_losses_and_weights(tmp_path):
    from safetensors.torch import load_file

    full = train_vae(VAETrainConfig(out=str(tmp_path / "full"), steps=4, **TINY), progress=False)
    part_cfg = VAETrainConfig(out=str(tmp_path / "part"), steps=4, **dict(TINY, stop_after=2))
    part = train_vae(part_cfg, progress=False)
    assert sorted(_rows(part)) == [1, 2] and not (part / "vae").exists()
    with pytest.raises(InputError, match="--resume"):
        train_vae(VAETrainConfig(out=str(part), steps=4, **TINY), progress=False)  # would overwrite
    with pytest.raises(InputError, match="other options"):
        train_vae(VAETrainConfig(out=str(part), steps=4, **dict(TINY, lr=1e-2)), resume=True, progress=False)
    train_vae(VAETrainConfig(out=str(part), steps=4, **TINY), resume=True, progress=False)
    want, got = _rows(full), _rows(part)
    assert sorted(got) == [1, 2, 3, 4]
    for s in (3, 4):
        for key in ("loss", "l1", "mse", "kl", "val_psnr_db"):
            assert got[s][key] == want[s][key], (s, key)
    a = load_file(str(full / "vae" / "diffusion_pytorch_model.safetensors"))
    b = load_file(str(part / "vae" / "diffusion_pytorch_model.safetensors"))
    assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)


@pytest.mark.parametrize(
    "over, needle",
    [
        (dict(frames=16), "frames"),
        (dict(crop=(80, 48)), "crop"),
        (dict(size=(64, 90)), "size"),
        (dict(base_seed=0), "held-out"),
        (dict(eval_first=990), "eval_first"),
        (dict(block_channels=(8, 8)), "block_channels"),
        (dict(lr=float("nan")), "lr"),
        (dict(hole_prob=1.5), "hole_prob"),
        (dict(init_from="/nonexistent/vae"), "init_from"),
        (dict(temporal=3), "temporal"),
        (dict(temporal=8), "temporal"),
        (dict(temporal=2, block_channels=(16,)), "block_channels"),
        (dict(temporal=2, frames=16, block_channels=(16, 32)), "2k\\+1"),
    ],
)
def test_bad_options_are_refused(over, needle):
    with pytest.raises(InputError, match=needle):
        VAETrainConfig(**over)


def test_a_vae_that_compresses_time_by_two():
    """``temporal=2`` with 2 blocks: x2 spatial, x2 temporal (17 frames -> 9 latent frames), decoded back to
    17 frames through the chunked causal path; the config's frame rule follows the factor (2k+1)."""
    cfg = VAETrainConfig(temporal=2, block_channels=(8, 16), frames=9, eval_frames=13, latent_channels=4)
    assert (cfg.temporal, cfg.frames, cfg.eval_frames) == (2, 9, 13)
    vae = build_vae(cfg.block_channels, 1, cfg.latent_channels, 8, (16, 24), temporal=cfg.temporal).eval()
    assert vae.config.temporal_compression_ratio == 2
    x = torch.from_numpy(eval_clip(3, 17, 16, 24))[None]
    with torch.no_grad():
        z = vae.encode(x).latent_dist.mode()
        y = vae.decode(z).sample
    assert tuple(z.shape) == (1, 4, 9, 8, 12) and tuple(y.shape) == tuple(x.shape)
    with pytest.raises(InputError, match="temporal"):
        build_vae((8, 16), 1, 4, 8, (16, 24), temporal=4)  # x4 needs 3 blocks


def test_a_widened_vae_starts_as_the_one_it_came_from_and_learns_on(tmp_path):
    """init_from: more latent channels, zero decoder weights on the new ones -> the same reconstruction."""
    from diffusers import AutoencoderKLCogVideoX

    from gsdit.dit.vae_model import build_vae, init_from_vae

    base = train_vae(VAETrainConfig(out=str(tmp_path / "base"), steps=4, **TINY), progress=False)
    src = AutoencoderKLCogVideoX.from_pretrained(base / "vae").eval()
    wide = build_vae((8, 8, 8), 1, 6, 2, (16, 24), seed=5)
    assert init_from_vae(wide, str(base / "vae")) == {"copied": len(wide.state_dict()) - 37, "widened": 37}
    wide.eval()
    x = torch.from_numpy(eval_clip(2, 9, 16, 24))[None]
    with torch.no_grad():
        za, zb = src.encode(x).latent_dist.mode(), wide.encode(x).latent_dist.mode()
        ya, yb = src.decode(za).sample, wide.decode(zb).sample
    assert torch.equal(za, zb[:, :4]) and tuple(zb.shape[:2]) == (1, 6)
    assert torch.allclose(ya, yb, atol=1e-5)
    # a training run started from it: its first loss is the trained base's, not a random network's
    cfg = {**TINY, "latent_channels": 6, "init_from": str(base / "vae")}
    run = train_vae(VAETrainConfig(out=str(tmp_path / "wide"), steps=2, **cfg), progress=False)
    fresh = train_vae(
        VAETrainConfig(out=str(tmp_path / "fresh"), steps=2, **{**cfg, "init_from": ""}), progress=False
    )
    assert float(_rows(run)[1]["loss"]) < float(_rows(fresh)[1]["loss"])
    # a VAE of other blocks, or with more latent channels than the new one, is refused
    with pytest.raises(InputError, match="block_out_channels"):
        init_from_vae(build_vae((8, 8, 16), 1, 6, 2, (16, 24)), str(base / "vae"))
    with pytest.raises(InputError, match="more than"):
        init_from_vae(build_vae((8, 8, 8), 1, 2, 2, (16, 24)), str(base / "vae"))


needs_shipped = pytest.mark.skipif(not SHIPPED.is_dir(), reason="weights/gsdit-vae-cpu-small not present")


def _shipped_psnr(seed: int) -> tuple[float, tuple[int, ...]]:
    """PSNR (reference formula) and latent shape of the shipped VAE on held-out scene ``seed``, 17x64x96."""
    from diffusers import AutoencoderKLCogVideoX

    vae = AutoencoderKLCogVideoX.from_pretrained(SHIPPED).eval()
    x = eval_clip(seed, 17, 64, 96)
    with torch.no_grad():
        z = vae.encode(torch.from_numpy(x)[None]).latent_dist.mode()
        y = vae.decode(z).sample[0].numpy()
    return _psnr(y, x), tuple(z.shape)


@needs_shipped
def test_shipped_vae_reproduces_its_model_card_and_beats_a_blur():
    """The card's per-clip numbers (eval.json) come out again; on a held-out scene outside them (seed 500) the
    VAE beats the 4x4 box blur of each frame (the mean of each 4x4 block, repeated) by >= 0.5 dB."""
    card = json.loads((SHIPPED.parent / "gsdit-vae-cpu-small.eval.json").read_text())
    got, shape = _shipped_psnr(0)
    assert shape == (1, card["latent_shape"][0], 5, 16, 24)
    assert got == pytest.approx(card["clips"][0]["psnr_db"], abs=0.01)
    x = eval_clip(500, 17, 64, 96)
    C, T, H, W = x.shape
    blur = x.reshape(C, T, H // 4, 4, W // 4, 4).mean((3, 5)).repeat(4, 2).repeat(4, 3)
    assert _shipped_psnr(500)[0] >= _psnr(blur, x) + 0.5


@needs_shipped
@pytest.mark.xfail(
    strict=True,
    reason="issue 14 asks for >= 28 dB; the CPU-trained VAE reaches 21.5 dB (weights/gsdit-vae-cpu-small.md)",
)
def test_shipped_vae_reaches_the_28_db_target():
    assert _shipped_psnr(500)[0] >= 28.0
