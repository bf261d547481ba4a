"""Per-channel latent normalisation (gsdit.dit.latent_norm): the map and its inverse, what training measures
and records in gsdit.json, and the pipeline's use of it."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest
import torch

from gsdit.dit.checkpoint import GSDiTMeta, read_meta, write_meta
from gsdit.dit.data import CachedGuidanceDataset
from gsdit.dit.generate import load_pipeline
from gsdit.dit.guidance import encode_guidance, frames_to_tensor, guidance_frame_indices
from gsdit.dit.latent_norm import ChannelNorm, measure_channel_norm
from gsdit.dit.train import train_dit
from gsdit.errors import InputError

RUN = dict(
    height=32,
    width=32,
    num_frames=9,
    synthetic_samples=4,
    train_batch_size=1,
    tiny_num_layers=1,
    max_train_steps=3,
    checkpointing_steps=3,
    final_sample=False,
    latent_norm="channel",
)


def test_apply_and_invert_are_inverse_and_whiten_each_channel():
    g = torch.Generator().manual_seed(0)
    mean = torch.tensor([2.0, -1.5, 0.3])
    std = torch.tensor([0.25, 0.6, 1.4])
    z = torch.randn(2, 5, 3, 4, 6, generator=g) * std[:, None, None] + mean[:, None, None]  # [B, T, C, h, w]
    norm = measure_channel_norm([z[0], z[1]], dim=1)
    zn = norm.apply(z, dim=2)
    per_channel = zn.movedim(2, 0).reshape(3, -1)
    np.testing.assert_allclose(per_channel.mean(1).numpy(), 0.0, atol=1e-4)
    np.testing.assert_allclose(per_channel.std(1).numpy(), 1.0, atol=1e-4)
    torch.testing.assert_close(norm.invert(zn, dim=2), z, atol=1e-5, rtol=1e-5)
    # channels on another axis: [C, N]
    flat = z.movedim(2, 0).reshape(3, -1)
    torch.testing.assert_close(norm.apply(flat, dim=0), per_channel, atol=1e-5, rtol=1e-5)
    with pytest.raises(ValueError, match="channels"):
        norm.apply(torch.zeros(1, 1, 4, 2, 2))


@pytest.mark.parametrize(
    "mean, std",
    [([0.0], [0.0]), ([0.0, 1.0], [1.0]), ([float("nan")], [1.0]), ([0.0], [-1.0]), ([], []), (["a"], [1.0])],
)
def test_bad_norms_are_refused(mean, std):
    with pytest.raises(InputError, match="latent_mean"):
        ChannelNorm(tuple(mean), tuple(std))


def test_gsdit_json_round_trip_and_refusals(tmp_path):
    meta = GSDiTMeta(base_in_channels=2, guidance_channels=2, latent_mean=[0.5, -0.5], latent_std=[0.3, 0.7])
    write_meta(tmp_path, meta)
    assert read_meta(tmp_path) == meta
    old = GSDiTMeta(base_in_channels=2, guidance_channels=2)  # a checkpoint from before: scalar only
    write_meta(tmp_path, old)
    assert read_meta(tmp_path).latent_mean is None
    for bad in (
        {"latent_mean": [0.5], "latent_std": [0.3]},
        {"latent_mean": [0.0, 0.0], "latent_std": [1, 0]},
    ):
        doc = json.loads(meta.to_json())
        doc.update(bad)
        (tmp_path / "gsdit.json").write_text(json.dumps(doc))
        with pytest.raises(InputError, match="gsdit.json"):
            read_meta(tmp_path)


@pytest.fixture(scope="module")
def channel_run(tmp_path_factory):
    return train_dit("tiny-cpu", dict(RUN, output_dir=str(tmp_path_factory.mktemp("norm")), run_name="cn"))


def test_training_records_the_norm_of_the_cached_latents(channel_run):
    """gsdit.json holds the mean and std per channel of the first clips' scaled posterior means, recomputed
    here from the cache files with numpy."""
    meta = read_meta(channel_run / "final")
    ds = CachedGuidanceDataset(channel_run / "cache")
    scale = ds.manifest["scaling_factor"]
    mus = []
    for i in range(len(ds)):
        post = ds[i]["posterior"].numpy().astype(np.float64)  # [T, 2C, h, w]
        mus.append(post[:, : post.shape[1] // 2] * scale)
    flat = np.concatenate([m.transpose(1, 0, 2, 3).reshape(m.shape[1], -1) for m in mus], axis=1)
    np.testing.assert_allclose(meta.latent_mean, flat.mean(1), atol=2e-6)
    np.testing.assert_allclose(meta.latent_std, flat.std(1, ddof=1), atol=2e-6)
    with (channel_run / "logs" / "train_log.csv").open() as f:
        assert len(list(csv.DictReader(f))) >= 1


def test_pipeline_encodes_and_decodes_through_the_norm(channel_run):
    """The guidance the transformer sees is the norm applied to the scaled guidance latents, and decoding
    inverts it: encode_video then decode_latents equals the VAE's own round trip."""
    pipe = load_pipeline(str(channel_run / "final"), device="cpu")
    norm = pipe.latent_norm
    assert norm is not None and list(norm.mean) == read_meta(channel_run / "final").latent_mean
    video = frames_to_tensor(np.random.default_rng(0).integers(0, 256, (9, 32, 32, 3), dtype=np.uint8))[None]
    with torch.no_grad():
        g = pipe.encode_guidance(video)
        raw = encode_guidance(pipe.vae, video[:, guidance_frame_indices(9)])
        torch.testing.assert_close(g, norm.apply(raw, dim=2))
        z = pipe.encode_video(video)
        mine = pipe.decode_latents(z)
        zv = pipe.vae.encode(video.movedim(1, 2)).latent_dist.mode()
        theirs = pipe.vae.decode(zv).sample
    torch.testing.assert_close(mine, theirs, atol=1e-4, rtol=1e-4)
