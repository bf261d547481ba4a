"""The synthetic training-set generator (encoding, resumability, seeds, CLI) and the PyTorch Dataset."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
import typer
from typer.testing import CliRunner

from gsdit.cli.synth import synth_app
from gsdit.core.seeds import EVAL_SEEDS, TRAIN_BASE_SEED, check_train_seeds
from gsdit.errors import InputError
from gsdit.synth.dataset import (
    OFFSET_SCALE,
    list_sequences,
    load_sequence,
    sequence_path,
    sequence_scene,
    write_dataset,
)
from gsdit.synth.groundtruth import dense_tracks
from gsdit.synth.raycast import render_scene
from gsdit.tracking.dataset import ColorJitter, DepthCorruption, SynthTrackingDataset

T, H, W = 6, 40, 48
NO_COLOR = ColorJitter(0, 0, 0, 0, 0, 0)
NO_DEPTH = DepthCorruption(scale_prob=0, frame_jitter=0, noise_prob=0, blur_prob=0)


@pytest.fixture(scope="module")
def root(tmp_path_factory):
    out = tmp_path_factory.mktemp("synth") / "ds"
    rep = write_dataset(out, 3, frames=T, height=H, width=W, workers=1, shard_size=2)
    assert rep.written == 3 and rep.skipped == 0 and not rep.failed
    return out


def test_layout_seeds_and_lossless_decoding(root):
    files = list_sequences(root)
    assert [f.relative_to(root).as_posix() for f in files] == [
        "shard-0000/seq-000000.npz",
        "shard-0000/seq-000001.npz",
        "shard-0001/seq-000002.npz",
    ]
    manifest = json.loads((root / "dataset.json").read_text())
    assert manifest["base_seed"] == TRAIN_BASE_SEED and manifest["frames"] == T
    seq = load_sequence(files[2])
    assert seq.seed == TRAIN_BASE_SEED + 2
    scene, q = sequence_scene(seq.seed, T, H, W)
    ref = render_scene(scene)
    gt = dense_tracks(scene, q)
    assert seq.tracks.query_frame == q and seq.scene == scene.to_dict()
    np.testing.assert_array_equal(seq.rgb, ref.rgb)
    np.testing.assert_array_equal(seq.ids, ref.ids)
    np.testing.assert_allclose(seq.depth, ref.depth, rtol=2**-11)  # float16
    np.testing.assert_allclose(seq.c2w, ref.c2w)
    np.testing.assert_array_equal(seq.tracks.visible, gt.visible)
    near = np.abs(gt.xy - gt.xy[q]) < 1000  # within the int16 offset range
    assert np.abs(seq.tracks.xy - gt.xy)[near].max() <= 0.5 / OFFSET_SCALE + 1e-4
    np.testing.assert_allclose(seq.tracks.depth, gt.depth, rtol=2**-11, atol=1e-6)


def test_resume_skips_complete_files_and_checks_parameters(root):
    victim = sequence_path(root, 1, shard_size=2)
    before = load_sequence(victim).rgb
    victim.unlink()
    (victim.parent / ".seq-000001.tmp.partial.npz").write_bytes(b"half-written")  # an interrupted write
    rep = write_dataset(root, 3, frames=T, height=H, width=W, workers=1, shard_size=2)
    assert rep.written == 1 and rep.skipped == 2
    np.testing.assert_array_equal(load_sequence(victim).rgb, before)  # deterministic rebuild
    with pytest.raises(InputError, match="other parameters.*frames"):
        write_dataset(root, 3, frames=T + 1, height=H, width=W, workers=1, shard_size=2)


def test_training_seeds_never_meet_evaluation_seeds(tmp_path):
    check_train_seeds(TRAIN_BASE_SEED, 10_000)
    check_train_seeds(EVAL_SEEDS.stop, 5)
    with pytest.raises(InputError, match="overlap the held-out evaluation seeds 0..999"):
        check_train_seeds(990, 20)
    with pytest.raises(InputError, match="overlap"):
        write_dataset(tmp_path / "bad", 2, frames=T, height=H, width=W, base_seed=0, workers=1)
    assert not (tmp_path / "bad").exists()


def test_parallel_workers_write_the_same_sequences(root, tmp_path):
    rep = write_dataset(tmp_path / "par", 2, frames=T, height=H, width=W, workers=2, shard_size=2)
    assert rep.written == 2
    for i in range(2):
        a = load_sequence(sequence_path(tmp_path / "par", i, 2))
        b = load_sequence(sequence_path(root, i, 2))
        np.testing.assert_array_equal(a.rgb, b.rgb)
        np.testing.assert_array_equal(a.tracks.xy, b.tracks.xy)


def test_cli_dataset(tmp_path):
    app = typer.Typer()
    app.add_typer(synth_app, name="synth")
    app.callback()(lambda: None)
    runner = CliRunner()
    res = runner.invoke(
        app,
        [
            "synth",
            "dataset",
            "--out",
            str(tmp_path / "c"),
            "--num",
            "1",
            "--frames",
            "3",
            "--size",
            "32",
            "--workers",
            "1",
        ],
    )
    assert res.exit_code == 0, res.output
    assert "1 written" in res.output and len(list_sequences(tmp_path / "c")) == 1
    res = runner.invoke(app, ["synth", "dataset", "--out", str(tmp_path / "d"), "--num", "1", "--size", "3x"])
    assert isinstance(res.exception, InputError) and "--size" in str(res.exception)


def test_dataset_items_crop_and_flip_consistently(root):
    plain = SynthTrackingDataset(root, crop=None, augment=False)
    assert len(plain) == 3
    full = plain[0]
    seq = load_sequence(plain.files[0])
    np.testing.assert_allclose(full["tracks_xy"].numpy(), seq.tracks.xy)
    assert full["frames"].shape == (T, 3, H, W) and full["frames"].dtype == torch.float32
    # a crop: query-frame tracks are the crop's own pixel grid, targets shift with the crop
    crop = SynthTrackingDataset(
        root, crop=(24, 32), augment=True, flip_prob=0.0, color=NO_COLOR, depth=NO_DEPTH
    )
    it = crop[0]
    q = int(it["query_frame"])
    ys, xs = np.meshgrid(np.arange(24) + 0.5, np.arange(32) + 0.5, indexing="ij")
    np.testing.assert_allclose(it["tracks_xy"][q, ..., 0].numpy(), xs, atol=1e-4)
    np.testing.assert_allclose(it["tracks_xy"][q, ..., 1].numpy(), ys, atol=1e-4)
    x0 = int(round(seq.K[0, 2] - float(it["K"][0, 2])))
    y0 = int(round(seq.K[1, 2] - float(it["K"][1, 2])))
    np.testing.assert_allclose(it["frames"].numpy(), full["frames"][:, :, y0 : y0 + 24, x0 : x0 + 32].numpy())
    # a flip mirrors images and tracks; projections with the flipped K and c2w stay consistent
    flip = SynthTrackingDataset(
        root, crop=(24, 32), augment=True, flip_prob=1.0, color=NO_COLOR, depth=NO_DEPTH
    )
    f = flip[0]
    np.testing.assert_allclose(f["frames"].numpy(), it["frames"].numpy()[..., ::-1])
    np.testing.assert_allclose(
        f["tracks_xy"][..., 0].numpy(), 32 - it["tracks_xy"][..., 0].numpy()[:, :, ::-1]
    )
    Kf, c2w = f["K"].numpy().astype(np.float64), f["c2w"].numpy()
    t = (q + 1) % T
    vis = f["tracks_visible"][t].numpy()
    i, j = np.nonzero(vis)
    z_q = f["depth_gt"][q].numpy()[i, j]
    Xq = np.stack(
        [(j + 0.5 - Kf[0, 2]) / Kf[0, 0] * z_q, (i + 0.5 - Kf[1, 2]) / Kf[1, 1] * z_q, z_q, 1 + 0 * z_q]
    )
    Xt = np.linalg.inv(c2w[t]) @ c2w[q] @ Xq  # exact for the static ground and room (ids 0, 1)
    u = Kf[0, 0] * Xt[0] / Xt[2] + Kf[0, 2]
    static = np.isin(seq.ids[q][y0 : y0 + 24, x0 : x0 + 32][:, ::-1][i, j], (0, 1))
    err = np.abs(u - f["tracks_xy"][t, i, j, 0].numpy())[static]
    assert err.size and np.median(err) < 0.05


def test_dataset_photometric_and_depth_augmentations(root):
    ds = SynthTrackingDataset(
        root, crop=(32, 40), seed=7, depth=DepthCorruption(scale_prob=1.0, blur_prob=1.0, noise_prob=1.0)
    )
    a, b = ds[1], ds[1]
    for k in a:
        torch.testing.assert_close(a[k], b[k])  # same (seed, epoch, index) -> same draw
    ds.set_epoch(1)
    c = ds[1]
    assert not torch.equal(a["frames"], c["frames"])
    assert 0.0 <= float(a["frames"].min()) and float(a["frames"].max()) <= 1.0
    s = float(a["depth_scale"])
    assert 0.7 <= s <= 1.4
    valid = a["depth"] > 0
    ratio = (a["depth"][valid] / a["depth_gt"][valid]).median()
    assert abs(float(ratio) / s - 1) < 0.05  # the corrupted input carries the global scale
    assert not torch.allclose(a["depth"] / s, a["depth_gt"], rtol=1e-3)  # and noise / blur on top
    # targets are untouched by the corruption
    plain = SynthTrackingDataset(root, crop=None, augment=False)[1]
    assert float(plain["depth_scale"]) == 1.0
    torch.testing.assert_close(plain["depth"], plain["depth_gt"])
