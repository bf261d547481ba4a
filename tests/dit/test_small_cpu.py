"""The ``small-cpu`` preset: a given VAE (here a random one of the shipped small VAE's config), the tiny T5, a
small transformer; the run's base, the latent scaling, a few training steps and resuming."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest
import torch

from gsdit.dit.checkpoint import load_gsdit_transformer
from gsdit.dit.config import load_config
from gsdit.dit.data import CachedGuidanceDataset, write_synthetic_pairs
from gsdit.dit.model import rotary_embeddings
from gsdit.dit.small_base import measure_latent_std
from gsdit.dit.synth_novel import hole_fraction, novel_view_pair
from gsdit.dit.train import train_dit
from gsdit.dit.train_export import final_eval, load_scheduler

# The small VAE's configuration (weights/gsdit-vae-cpu-small): ×4 spatial, ×4 temporal, 16 latent channels.
VAE_CONFIG = dict(
    in_channels=3,
    out_channels=3,
    down_block_types=("CogVideoXDownBlock3D",) * 3,
    up_block_types=("CogVideoXUpBlock3D",) * 3,
    block_out_channels=(32, 64, 64),
    latent_channels=16,
    layers_per_block=1,
    norm_num_groups=8,
    temporal_compression_ratio=4,
    sample_height=64,
    sample_width=96,
)


@pytest.fixture(scope="module")
def small_inputs(tmp_path_factory):
    """(random VAE folder, 4 toy pairs at 64×96×17)."""
    from diffusers import AutoencoderKLCogVideoX

    root = tmp_path_factory.mktemp("small")
    torch.manual_seed(0)
    AutoencoderKLCogVideoX(**VAE_CONFIG).save_pretrained(root / "vae")
    write_synthetic_pairs(root / "pairs", n=4, height=64, width=96, num_frames=17, seed=0)
    return root / "vae", root / "pairs"


def _ov(tmp_path: Path, vae: Path, pairs: Path, **kw) -> dict:
    base = dict(
        vae_path=str(vae),
        data_dir=str(pairs),
        output_dir=str(tmp_path),
        train_batch_size=2,
        max_train_steps=4,
        lr_warmup_steps=1,
        log_every=1,
        checkpointing_steps=2,
        final_sample=False,
        sample_posterior=False,  # a random VAE's posterior is wide: its draws would be noise
    )
    return {**base, **kw}


def _losses(run: Path) -> dict[int, str]:
    with (run / "logs" / "train_log.csv").open() as f:
        return {int(r["step"]): r["loss"] for r in csv.DictReader(f)}


def test_small_cpu_preset_validates():
    cfg = load_config("small-cpu")
    assert (cfg.height, cfg.width, cfg.num_frames) == (64, 96, 17)
    assert cfg.base_model is None and cfg.vae_path == "weights/gsdit-vae-cpu-small"


def test_small_cpu_base_uses_the_vae_and_unit_variance_scaling(tmp_path, small_inputs):
    from diffusers import AutoencoderKLCogVideoX

    vae_dir, pairs = small_inputs
    run = train_dit("small-cpu", _ov(tmp_path, vae_dir, pairs, run_name="r", max_train_steps=1))
    base_vae = AutoencoderKLCogVideoX.from_pretrained(run / "base" / "vae")
    given = AutoencoderKLCogVideoX.from_pretrained(vae_dir)
    for (k, a), (_, b) in zip(base_vae.state_dict().items(), given.state_dict().items(), strict=True):
        assert torch.equal(a, b), k
    # scaling_factor = 1/std of the posterior means of the data (independent recomputation)
    std, _ = measure_latent_std(given, pairs, 64, 96, 17)
    assert base_vae.config.scaling_factor == pytest.approx(1.0 / std, rel=1e-5)
    ds = CachedGuidanceDataset(run / "cache")
    item = ds[0]
    assert item["posterior"].shape == (5, 32, 16, 24)  # ×4 spatial: latents 16×24, not 8×12
    assert item["guidance"].shape == (5, 16, 16, 24)
    assert ds.manifest["scaling_factor"] == pytest.approx(1.0 / std, rel=1e-5)
    tr, meta = load_gsdit_transformer(run / "final")
    assert (tr.config.num_layers, tr.config.num_attention_heads, tr.config.attention_head_dim) == (4, 4, 32)
    assert meta.base_in_channels == 16 and meta.guidance_channels == 16
    assert json.loads((run / "final" / "gsdit.json").read_text())["format"] == "gsdit-dit"


def test_small_cpu_steps_lower_the_loss_and_resume_gives_the_same_losses(tmp_path, small_inputs):
    vae_dir, pairs = small_inputs
    ov = _ov(tmp_path, vae_dir, pairs, learning_rate=3e-3)
    full = train_dit("small-cpu", dict(ov, run_name="full", max_train_steps=6))
    # the loss on fixed (t, noise) of the initial (widened, zero-guidance) model vs. the trained one
    ds = CachedGuidanceDataset(full / "cache")
    sched = load_scheduler(str(full / "base"))
    init, _ = load_gsdit_transformer(full / "base")
    before = final_eval(tmp_path, init, ds, sched, 0, rotary_embeddings, "cpu")["guidance"]
    after = json.loads((full / "final_eval.json").read_text())["guidance"]
    assert np.isfinite(after) and after < 0.8 * before, (before, after)
    part = train_dit("small-cpu", dict(ov, run_name="part", max_train_steps=6, stop_after_steps=3))
    resumed = train_dit("small-cpu", dict(ov, max_train_steps=6, resume=str(part)))
    assert _losses(resumed) == _losses(full) and sorted(_losses(full)) == list(range(1, 7))


def test_novel_view_pair_has_holes_where_the_field_saw_nothing():
    truth, guide, alpha, _ = novel_view_pair(2_500_000, 9, 32, 48, "left", 30.0)
    holes = hole_fraction(alpha)
    assert holes[0] == 0.0 and holes.max() > 0.05  # frame 0 is the reference view: fully covered
    t = int(np.argmax(holes))
    covered = alpha[t] >= 0.5
    err = np.abs(guide[t].astype(float) - truth[t].astype(float)).mean(-1)
    assert err[covered].mean() < err[~covered].mean()  # the render matches the truth where it covers
