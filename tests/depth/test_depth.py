"""Depth sources (gsdit.depth): files, registration with the clip, scale policy, transformers models."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest
from paths import DATA

from gsdit.depth import (
    DepthModel,
    align_scale,
    disparity_to_depth,
    is_model_source,
    load_depth,
    model_depth_kind,
    save_depth,
)
from gsdit.errors import InputError
from gsdit.io import load_clip, preprocess_geometry, write_frames


def make_folder_clip(folder: Path, T: int, H: int, W: int, **kw):
    """A clip from a PNG folder whose frame t has grey level 10 t (for checking frame selection)."""
    write_frames(folder, np.stack([np.full((H, W, 3), 10 * t, np.uint8) for t in range(T)]))
    return load_clip(folder, **kw)


def write_depth_pngs(folder: Path, mm: np.ndarray) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    for t, d in enumerate(mm):
        assert cv2.imwrite(str(folder / f"depth_{t}.png"), d.astype(np.uint16))


# ---------------------------------------------------------------------------------------------------------
# files


def test_png16_folder_millimetres(tmp_path):
    rng = np.random.default_rng(0)
    mm = rng.integers(300, 8000, (12, 24, 32)).astype(np.uint16)
    mm[:, :3, :5] = 0  # no measurement
    write_depth_pngs(tmp_path / "depth", mm)  # depth_0 ... depth_11: natural order matters
    frames = np.zeros((12, 24, 32, 3), np.uint8)
    d = load_depth(str(tmp_path / "depth"), frames)
    assert d.dtype == np.float32 and d.shape == (12, 24, 32)
    np.testing.assert_allclose(d, mm.astype(np.float64) / 1000.0, rtol=1e-6)
    assert np.all(d[:, :3, :5] == 0)
    d2 = load_depth(tmp_path / "depth", frames, scale=0.0001)  # 0.1 mm units
    np.testing.assert_allclose(d2, mm.astype(np.float64) / 10000.0, rtol=1e-6)


def test_save_depth_round_trip(tmp_path):
    rng = np.random.default_rng(1)
    depth = rng.uniform(0.5, 6.0, (3, 10, 12)).astype(np.float32)
    depth[0, 0, 0] = np.nan
    depth[1, 1, 1] = -1.0
    frames = np.zeros((3, 10, 12, 3), np.uint8)
    clean = depth.copy()
    clean[0, 0, 0] = clean[1, 1, 1] = 0.0
    for name in ("d.npy", "d.npz", "pngs"):
        save_depth(tmp_path / name, depth)
        back = load_depth(tmp_path / name, frames)
        np.testing.assert_allclose(back, clean, atol=0.0005 + 1e-6 if name == "pngs" else 0)
        assert back[0, 0, 0] == 0 and back[1, 1, 1] == 0


def test_npz_keys_and_scale(tmp_path):
    frames = np.zeros((2, 4, 6, 3), np.uint8)
    a = np.arange(48, dtype=np.float32).reshape(2, 4, 6)
    np.savez(tmp_path / "only.npz", something=a)
    np.testing.assert_array_equal(load_depth(tmp_path / "only.npz", frames), a)
    np.savez(tmp_path / "two.npz", depth=a * 2, conf=a)
    np.testing.assert_array_equal(load_depth(tmp_path / "two.npz", frames), a * 2)
    np.savez(tmp_path / "bad.npz", x=a, y=a)
    with pytest.raises(InputError, match="no 'depth' array"):
        load_depth(tmp_path / "bad.npz", frames)
    np.save(tmp_path / "mm.npy", (a * 1000).astype(np.uint16))
    np.testing.assert_allclose(load_depth(tmp_path / "mm.npy", frames, scale=0.001), a, rtol=1e-6)


def test_non_finite_and_negative_become_zero(tmp_path):
    a = np.ones((1, 3, 3), np.float32)
    a[0, 0, 0], a[0, 1, 1], a[0, 2, 2] = np.inf, np.nan, -2.0
    np.save(tmp_path / "d.npy", a)
    d = load_depth(tmp_path / "d.npy", np.zeros((1, 3, 3, 3), np.uint8))
    assert d[0, 0, 0] == d[0, 1, 1] == d[0, 2, 2] == 0 and d.sum() == 6


def test_errors(tmp_path):
    frames = np.zeros((49, 320, 512, 3), np.uint8)
    np.save(tmp_path / "x.npy", np.ones((10, 240, 320), np.float32))
    with pytest.raises(InputError, match=r"depth x\.npy has shape \(10, 240, 320\), the clip is 49x320x512"):
        load_depth(tmp_path / "x.npy", frames)
    np.save(tmp_path / "y.npy", np.ones((49, 240, 300), np.float32))
    with pytest.raises(InputError, match=r"depth y\.npy has shape \(49, 240, 300\), the clip is 49x320x512"):
        load_depth(tmp_path / "y.npy", frames)
    with pytest.raises(InputError, match="does not exist"):
        load_depth(tmp_path / "missing.npy", frames)
    (tmp_path / "d.txt").write_text("1 2 3")
    with pytest.raises(InputError, match="unsupported depth file"):
        load_depth(tmp_path / "d.txt", frames)
    (tmp_path / "empty").mkdir()
    with pytest.raises(InputError, match="no image files"):
        load_depth(tmp_path / "empty", frames)
    (tmp_path / "eight").mkdir()
    cv2.imwrite(str(tmp_path / "eight" / "0.png"), np.full((4, 4), 9, np.uint8))
    with pytest.raises(InputError, match="8-bit"):
        load_depth(tmp_path / "eight", np.zeros((1, 4, 4, 3), np.uint8))


def test_same_aspect_is_resized_nearest(tmp_path):
    d = np.ones((2, 12, 16), np.float32)
    d[:, :, 8:] = 4.0
    np.save(tmp_path / "half.npy", d)
    out = load_depth(tmp_path / "half.npy", np.zeros((2, 24, 32, 3), np.uint8))
    assert out.shape == (2, 24, 32) and set(np.unique(out)) == {1.0, 4.0}
    assert np.all(out[:, :, :16] == 1.0) and np.all(out[:, :, 16:] == 4.0)


def test_frame_selection_follows_the_clip(tmp_path):
    clip = make_folder_clip(tmp_path / "frames", 10, 8, 8, start=1, stride=3, max_frames=3)
    assert clip.meta["frame_indices"] == [1, 4, 7]
    full = np.stack([np.full((8, 8), 1.0 + t, np.float32) for t in range(10)])
    np.save(tmp_path / "full.npy", full)  # covers the whole source video
    d = load_depth(tmp_path / "full.npy", clip)
    np.testing.assert_array_equal(d[:, 0, 0], [2.0, 5.0, 8.0])
    np.save(tmp_path / "sel.npy", full[[1, 4, 7]])  # already selected for the clip
    np.testing.assert_array_equal(load_depth(tmp_path / "sel.npy", clip)[:, 0, 0], [2.0, 5.0, 8.0])
    write_depth_pngs(tmp_path / "pngs", (full * 1000).astype(np.uint16))
    np.testing.assert_allclose(load_depth(tmp_path / "pngs", clip)[:, 0, 0], [2.0, 5.0, 8.0])
    np.save(tmp_path / "short.npy", full[:6])  # neither 3 frames nor reaching source frame 7
    with pytest.raises(InputError, match=r"source frames 1\.\.7"):
        load_depth(tmp_path / "short.npy", clip)
    # explicit indices for plain frames
    d = load_depth(tmp_path / "full.npy", np.zeros((2, 8, 8, 3), np.uint8), indices=[0, 9])
    np.testing.assert_array_equal(d[:, 0, 0], [1.0, 10.0])


def test_source_size_depth_gets_the_clip_crop(tmp_path):
    H0, W0 = 30, 50
    clip = make_folder_clip(tmp_path / "frames", 2, H0, W0, size=(16, 16))
    yy, xx = np.mgrid[0:H0, 0:W0]
    src = np.stack([1.0 + yy + 100.0 * xx] * 2).astype(np.float32)  # encodes the source pixel
    np.save(tmp_path / "src.npy", src)
    d = load_depth(tmp_path / "src.npy", clip)
    assert d.shape == (2, 16, 16)
    # each output pixel centre maps back to a continuous source point; its depth is that source pixel's
    geo = preprocess_geometry((H0, W0), (16, 16))
    sx, sy = geo.scale
    jj, ii = np.meshgrid(np.arange(16) + 0.5, np.arange(16) + 0.5)
    x_src, y_src = (jj + geo.offset[1]) / sx, (ii + geo.offset[0]) / sy
    np.testing.assert_array_equal(d[0], 1.0 + np.floor(y_src) + 100.0 * np.floor(x_src))


def test_half_resolution_source_depth(tmp_path):
    clip = make_folder_clip(tmp_path / "frames", 2, 40, 60, size=(32, 32))  # crop changes the aspect
    full = np.ones((2, 40, 60), np.float32)
    full[:, :, 30:] = 3.0
    np.save(tmp_path / "full.npy", full)
    np.save(tmp_path / "half.npy", full[:, ::2, ::2])  # 30x20: the source's aspect, not the clip's
    np.testing.assert_array_equal(
        load_depth(tmp_path / "half.npy", clip), load_depth(tmp_path / "full.npy", clip)
    )


# ---------------------------------------------------------------------------------------------------------
# scale policy


def test_disparity_policy():
    rng = np.random.default_rng(2)
    z_true = rng.uniform(1.0, 8.0, (3, 20, 30))
    disp = 0.7 / z_true + 0.2  # affine-invariant disparity
    disp[2] = disp[0]  # same content in frames 0 and 2
    disp[1] *= 1.3  # different content in frame 1
    disp[0, 0, 0] = np.nan
    z = disparity_to_depth(disp, median_depth=2.0, max_depth_ratio=50.0)
    valid = z > 0
    assert not valid[0, 0, 0] and valid.sum() == z.size - 1
    assert np.median(z[0][valid[0]]) == pytest.approx(2.0, rel=1e-5)
    assert z[valid].max() / z[valid].min() == pytest.approx(50.0, rel=1e-4)
    np.testing.assert_allclose(z[2][valid[0]], z[0][valid[0]], rtol=1e-6)  # one map for the whole clip
    assert np.median(z[1]) != pytest.approx(2.0, rel=0.05)  # frame 1 is not renormalised on its own
    # depth order is the reverse of disparity order
    f = disp[1].ravel()
    assert np.all(np.diff(z[1].ravel()[np.argsort(f)]) <= 1e-6)


def test_align_scale():
    rng = np.random.default_rng(3)
    z = rng.uniform(0.5, 3.0, (2, 16, 16)).astype(np.float32)
    ref = 3.7 * z
    sparse = np.zeros_like(ref)
    pick = rng.random(ref.shape) < 0.05
    sparse[pick] = ref[pick]
    sparse[0, 0, 0] = np.nan
    aligned, s = align_scale(z, sparse)
    assert s == pytest.approx(3.7, rel=1e-6)
    np.testing.assert_allclose(aligned, ref, rtol=1e-5)
    with pytest.raises(InputError):
        align_scale(z, np.zeros_like(z))


# ---------------------------------------------------------------------------------------------------------
# models


def tiny_depth_anything(folder: Path) -> Path:
    """A randomly initialised Depth Anything (Dinov2 backbone, hidden size 32) saved with its processor."""
    import torch
    from transformers import DepthAnythingConfig, DepthAnythingForDepthEstimation, Dinov2Config
    from transformers.models.dpt.image_processing_pil_dpt import DPTImageProcessorPil

    torch.manual_seed(0)
    backbone = Dinov2Config(
        hidden_size=32,
        num_hidden_layers=2,
        num_attention_heads=2,
        intermediate_size=64,
        patch_size=14,
        image_size=56,
        out_features=["stage1", "stage2"],
        reshape_hidden_states=False,
    )
    cfg = DepthAnythingConfig(
        backbone_config=backbone,
        reassemble_hidden_size=32,
        neck_hidden_sizes=[16, 32],
        reassemble_factors=[2, 1],
        fusion_hidden_size=16,
        head_hidden_size=8,
        patch_size=14,
    )
    model = DepthAnythingForDepthEstimation(cfg).eval()
    with torch.no_grad():  # fan-in scaled weights, so that the random output varies over the image
        for p in model.parameters():
            if p.ndim > 1:
                p.normal_(0.0, 1.0 / np.sqrt(p[0].numel()))
    model.save_pretrained(folder)
    DPTImageProcessorPil(
        size={"height": 56, "width": 56}, keep_aspect_ratio=True, ensure_multiple_of=14
    ).save_pretrained(folder)
    return folder


@pytest.fixture(scope="module")
def tiny_da(tmp_path_factory) -> Path:
    return tiny_depth_anything(tmp_path_factory.mktemp("tiny_da"))


def test_tiny_depth_anything(tiny_da):
    frames = np.random.default_rng(4).integers(0, 256, (5, 30, 44, 3), dtype=np.uint8)
    model = DepthModel.from_pretrained(tiny_da)
    assert model.kind == "relative-disparity"
    raw = model.predict(frames, batch_size=2, progress=False)
    assert raw.shape == (5, 30, 44) and raw.dtype == np.float32 and np.all(np.isfinite(raw))
    assert raw.std() > 0  # not a constant map
    depth = model.predict_depth(frames, batch_size=2, progress=False)
    assert depth.shape == (5, 30, 44) and np.all(np.isfinite(depth)) and np.all(depth > 0)
    assert np.median(depth[0]) == pytest.approx(2.0, rel=1e-4)
    # load_depth on a clip: the folder is recognised as a model; hf: prefix works too
    via = load_depth(str(tiny_da), frames, batch_size=3, progress=False)
    np.testing.assert_allclose(via, depth, rtol=1e-4)  # batching does not change the result
    assert is_model_source(tiny_da) and is_model_source("hf:" + str(tiny_da))
    metric = load_depth(tiny_da, frames, kind="metric", progress=False)  # override: raw values as metres
    np.testing.assert_allclose(metric, np.maximum(raw, 0), rtol=1e-5)


def test_tiny_dpt_and_zoedepth(tmp_path):
    import torch
    from transformers import (
        BeitConfig,
        DPTConfig,
        DPTForDepthEstimation,
        ZoeDepthConfig,
        ZoeDepthForDepthEstimation,
    )
    from transformers.models.dpt.image_processing_pil_dpt import DPTImageProcessorPil
    from transformers.models.zoedepth.image_processing_pil_zoedepth import ZoeDepthImageProcessorPil

    torch.manual_seed(0)
    frames = np.random.default_rng(5).integers(0, 256, (2, 30, 40, 3), dtype=np.uint8)
    common = dict(hidden_size=32, num_hidden_layers=4, num_attention_heads=2, intermediate_size=64)
    neck = dict(neck_hidden_sizes=[8, 16, 16, 32], fusion_hidden_size=16, reassemble_factors=[4, 2, 1, 0.5])
    dpt = DPTConfig(**common, **neck, image_size=32, patch_size=8, backbone_out_indices=[0, 1, 2, 3])
    DPTForDepthEstimation(dpt).save_pretrained(tmp_path / "dpt")
    DPTImageProcessorPil(size={"height": 32, "width": 32}, keep_aspect_ratio=False).save_pretrained(
        tmp_path / "dpt"
    )
    m = DepthModel.from_pretrained(tmp_path / "dpt")
    assert m.kind == "relative-disparity"
    assert m.predict(frames, progress=False).shape == (2, 30, 40)

    beit = BeitConfig(
        **common, image_size=32, patch_size=8, out_indices=[1, 2, 3, 4], reshape_hidden_states=False
    )
    bins = [{"n_bins": 8, "min_depth": 0.001, "max_depth": 10.0, "name": "nyu"}]
    zoe = ZoeDepthConfig(
        backbone_config=beit,
        **neck,
        bottleneck_features=16,
        num_attractors=[4, 4, 4, 4],
        bin_embedding_dim=8,
        num_relative_features=8,
        bin_configurations=bins,
        patch_size=8,
    )
    ZoeDepthForDepthEstimation(zoe).save_pretrained(tmp_path / "zoe")
    ZoeDepthImageProcessorPil(size={"height": 32, "width": 32}, ensure_multiple_of=8).save_pretrained(
        tmp_path / "zoe"
    )
    m = DepthModel.from_pretrained(tmp_path / "zoe")
    assert m.kind == "metric" and m.processor.do_pad  # the padding is cut off in post-processing
    d = m.predict_depth(frames, progress=False)
    assert d.shape == (2, 30, 40) and np.all(np.isfinite(d)) and np.all(d > 0)


def test_model_kind_rule():
    from types import SimpleNamespace as NS

    assert (
        model_depth_kind(NS(model_type="depth_anything", depth_estimation_type="relative"))
        == "relative-disparity"
    )
    assert model_depth_kind(NS(model_type="depth_anything", depth_estimation_type="metric")) == "metric"
    assert model_depth_kind(NS(model_type="zoedepth")) == "metric"
    assert model_depth_kind(NS(model_type="dpt")) == "relative-disparity"
    assert model_depth_kind(NS(model_type="dpt"), kind="relative-depth") == "relative-depth"
    with pytest.raises(InputError, match="pass kind="):
        model_depth_kind(NS(model_type="mystery"))
    with pytest.raises(InputError, match="depth kind"):
        model_depth_kind(NS(model_type="dpt"), kind="absolute")


def test_offline_hub_id_is_a_clear_error(monkeypatch, tmp_path):
    import huggingface_hub.constants as hc

    monkeypatch.setenv("HF_HUB_OFFLINE", "1")
    monkeypatch.setattr(hc, "HF_HUB_OFFLINE", True)
    monkeypatch.setenv("HF_HOME", str(tmp_path / "hf"))
    monkeypatch.setattr(hc, "HF_HUB_CACHE", str(tmp_path / "hf" / "hub"))
    assert is_model_source("gsdit-test/no-such-depth-model")
    assert not is_model_source(tmp_path / "missing.npy") and not is_model_source("./some/dir")
    with pytest.raises(
        InputError, match=r"cannot load depth model 'gsdit-test/no-such-depth-model': .*offline\?"
    ):
        load_depth("gsdit-test/no-such-depth-model", np.zeros((1, 8, 8, 3), np.uint8))
    (tmp_path / "noconfig").mkdir()
    with pytest.raises(InputError, match="has no config.json"):
        DepthModel.from_pretrained(tmp_path / "noconfig")


# ---------------------------------------------------------------------------------------------------------
# real data


def test_7scenes_depth():
    folder = DATA / "rgbd-7scenes"
    if not (folder / "frame-000000.depth.png").is_file():
        pytest.skip(f"real data not found at {folder}")
    clip = load_clip(
        folder, pattern="*.color.jpg", K=folder / "camera-intrinsics.txt", max_frames=4, stride=5
    )
    d = load_depth(folder, clip, pattern="*.depth.png")
    assert d.shape == (4, 480, 640)
    raw = cv2.imread(str(folder / "frame-000005.depth.png"), cv2.IMREAD_UNCHANGED)
    np.testing.assert_allclose(d[1], raw / 1000.0, rtol=1e-6)  # frame selection and millimetres
    assert 0.03 < (d == 0).mean() < 0.25  # about 11% holes
    assert 0.3 < np.median(d[d > 0]) < 5.0
    small = load_clip(folder, pattern="*.color.jpg", size=(320, 512), max_frames=4, stride=5)
    ds = load_depth(folder, small, pattern="*.depth.png")
    assert ds.shape == (4, 320, 512)
    assert 0.03 < (ds == 0).mean() < 0.25
