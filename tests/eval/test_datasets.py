"""Benchmark readers on small files written here in the official formats."""

from __future__ import annotations

import io
import pickle

import cv2
import numpy as np
import pytest
from PIL import Image

from gsdit.errors import InputError
from gsdit.eval.datasets import (
    decode_jpeg,
    iter_tapvid_pickle,
    load_tapvid3d_npz,
    resize_video,
    sample_queries_first,
    sample_queries_strided,
    tapvid3d_eval_scale,
)
from gsdit.eval.tapvid import compute_tapvid_metrics

T, H, W = 7, 24, 32


def _davis_video(seed: int = 0) -> dict:
    """7 constant-colour frames of 24×32; 3 tracks: 0 always visible, 1 visible from frame 2, 2 never."""
    rng = np.random.default_rng(seed)
    colours = rng.integers(0, 256, (T, 3))
    video = np.broadcast_to(colours[:, None, None, :], (T, H, W, 3)).astype(np.uint8).copy()
    points = rng.uniform(0, 1, (3, T, 2)).astype(np.float32)
    occluded = np.zeros((3, T), bool)
    occluded[1, :2] = True
    occluded[2] = True
    return {"video": video, "points": points, "occluded": occluded}


def _write_pickle(path, data):
    with open(path, "wb") as f:
        pickle.dump(data, f)
    return path


def test_davis_pickle_strided(tmp_path):
    ex = _davis_video()
    path = _write_pickle(tmp_path / "tapvid_davis.pkl", {"bear": ex})
    (s,) = list(iter_tapvid_pickle(path, query_mode="strided"))
    # Stride 5 -> query frames 0 and 5. Frame 0: track 0 visible; frame 5: tracks 0 and 1.
    np.testing.assert_array_equal(s["trackgroup"], [[0, 0, 1]])
    raster = ex["points"].astype(np.float64) * 256.0  # official: points * (W, H) of the 256×256 frames
    q = s["query_points"][0]
    np.testing.assert_allclose(q[:, 0], [0, 5, 5])
    np.testing.assert_allclose(q[:, 1:], raster[[0, 0, 1], [0, 5, 5]][:, ::-1], rtol=1e-6)  # (y, x)
    np.testing.assert_allclose(s["target_points"][0], raster[[0, 0, 1]], rtol=1e-6)
    np.testing.assert_array_equal(s["occluded"][0], ex["occluded"][[0, 0, 1]])
    assert s["video"].shape == (1, T, 256, 256, 3) and s["video"].dtype == np.float32
    # Constant frames stay constant through the Lanczos resize; video = c / 255 · 2 − 1.
    c = ex["video"][:, 0, 0].astype(np.float32)
    np.testing.assert_allclose(s["video"][0, :, 100, 37], c / 255 * 2 - 1, atol=1.5 / 127.5)
    # gsdit extras.
    assert s["name"] == "bear" and s["source_hw"] == (H, W)
    assert s["frames"].shape == (T, 256, 256, 3) and s["frames"].dtype == np.uint8
    np.testing.assert_array_equal(s["query_t"], [0, 5, 5])
    np.testing.assert_allclose(s["query_xy"], q[:, [2, 1]] + 0.5)
    np.testing.assert_allclose(s["target_xy"], s["target_points"][0] + 0.5)


def test_davis_pickle_first_and_native_resolution(tmp_path):
    ex = _davis_video(1)
    path = _write_pickle(tmp_path / "davis.pkl", {"a": ex, "b": _davis_video(2)})
    samples = list(iter_tapvid_pickle(path, query_mode="first", resolution=None))
    assert [s["name"] for s in samples] == ["a", "b"]
    s = samples[0]
    # Track 2 is never visible -> dropped; track 0 queried at t=0, track 1 at its first visible t=2.
    np.testing.assert_array_equal(s["trackgroup"], [[0, 1]])
    np.testing.assert_allclose(s["query_points"][0, :, 0], [0, 2])
    raster = ex["points"].astype(np.float64) * [W, H]  # stored size kept
    np.testing.assert_allclose(s["target_points"][0], raster[:2], rtol=1e-6)
    np.testing.assert_allclose(s["query_points"][0, 1, 1:], raster[1, 2, ::-1], rtol=1e-6)
    assert s["video"].shape == (1, T, H, W, 3)
    np.testing.assert_array_equal(s["frames"], ex["video"])


def test_rgb_stacking_list_and_non_square_resolution(tmp_path):
    path = _write_pickle(tmp_path / "rgb_stacking.pkl", [_davis_video(3), _davis_video(4)])
    samples = list(iter_tapvid_pickle(path, query_mode="strided", resolution=(64, 128)))
    assert [s["name"] for s in samples] == ["rgb_stacking/0", "rgb_stacking/1"]
    ex = _davis_video(3)
    np.testing.assert_allclose(samples[0]["target_points"][0, 0], ex["points"][0] * [128, 64], rtol=1e-6)
    assert samples[0]["frames"].shape == (T, 64, 128, 3)


def test_kinetics_jpeg_frames_are_decoded(tmp_path):
    ex = _davis_video(5)
    jpegs = []
    for frame in ex["video"]:
        buf = io.BytesIO()
        Image.fromarray(frame).save(buf, format="JPEG", quality=95)
        jpegs.append(buf.getvalue())
    ex["video"] = jpegs
    path = _write_pickle(tmp_path / "0_of_0010.pkl", {"clip": ex})
    (s,) = list(iter_tapvid_pickle(path, resolution=None))
    want = _davis_video(5)["video"]
    assert s["frames"].shape == want.shape
    assert np.abs(s["frames"].astype(int) - want).max() <= 3  # JPEG of flat colours: near-exact


def test_reader_output_feeds_the_metric(tmp_path):
    # Perfect predictions of the reader's own targets score 1 everywhere (strided: query frames excluded).
    path = _write_pickle(tmp_path / "d.pkl", {"v": _davis_video(6)})
    for mode in ("first", "strided"):
        (s,) = list(iter_tapvid_pickle(path, query_mode=mode))
        m = compute_tapvid_metrics(
            s["query_points"], s["occluded"], s["target_points"], s["occluded"], s["target_points"], mode
        )
        assert m["average_jaccard"][0] == 1.0 and m["occlusion_accuracy"][0] == 1.0


def test_sample_queries_hand_cases():
    occ = np.array([[1, 0, 0, 0, 0, 0, 1], [0, 1, 1, 1, 1, 1, 0]], bool)
    pts = np.arange(2 * 7 * 2, dtype=float).reshape(2, 7, 2)
    frames = np.zeros((7, 2, 2, 3))
    s = sample_queries_strided(occ, pts, frames, query_stride=3)
    # Frames 0, 3, 6: frame 0 -> track 1; frame 3 -> track 0; frame 6 -> track 1.
    np.testing.assert_array_equal(s["trackgroup"], [[1, 0, 1]])
    np.testing.assert_array_equal(s["query_points"][0], [[0, pts[1, 0, 1], pts[1, 0, 0]],
                                                         [3, pts[0, 3, 1], pts[0, 3, 0]],
                                                         [6, pts[1, 6, 1], pts[1, 6, 0]]])  # fmt: skip
    assert s["video"].shape == (1, 7, 2, 2, 3)
    f = sample_queries_first(occ, pts, frames)
    np.testing.assert_array_equal(
        f["query_points"][0], [[1, pts[0, 1, 1], pts[0, 1, 0]], [0, pts[1, 0, 1], pts[1, 0, 0]]]
    )
    with pytest.raises(InputError, match="query_stride"):
        sample_queries_strided(occ, pts, frames, query_stride=0)


def test_resize_and_decode_helpers():
    frames = np.zeros((2, 10, 20, 3), np.uint8)
    frames[:, :, 10:] = 200
    out = resize_video(frames, (5, 40))
    assert out.shape == (2, 5, 40, 3)
    assert out[0, 2, 0, 0] == 0 and out[0, 2, 39, 0] == 200
    with pytest.raises(InputError, match="JPEG"):
        decode_jpeg(b"not a jpeg")


def test_tapvid_pickle_errors(tmp_path):
    with pytest.raises(InputError, match="not found"):
        list(iter_tapvid_pickle(tmp_path / "missing.pkl"))
    bad = _write_pickle(tmp_path / "bad.pkl", {"v": {"video": np.zeros((2, 4, 4, 3), np.uint8)}})
    with pytest.raises(InputError, match="'points'"):
        list(iter_tapvid_pickle(bad))
    with pytest.raises(InputError, match="query_mode"):
        list(iter_tapvid_pickle(bad, query_mode="every"))


# --- TAPVid-3D ------------------------------------------------------------------------------------------


def _write_tapvid3d(path, n=4, t=3, h=48, w=64, object_jpegs=False, keys=None):
    rng = np.random.default_rng(9)
    frames = rng.integers(0, 256, (t, h, w, 3), dtype=np.uint8)
    frames[:] = frames[:, :1, :1]  # flat frames: JPEG keeps them nearly exact
    jpegs = [cv2.imencode(".jpg", f[..., ::-1], [cv2.IMWRITE_JPEG_QUALITY, 95])[1].tobytes() for f in frames]
    arrays = {
        "images_jpeg_bytes": np.array(jpegs, dtype=object) if object_jpegs else np.array(jpegs),
        "tracks_XYZ": np.concatenate([rng.normal(0, 1, (t, n, 2)), rng.uniform(1, 5, (t, n, 1))], -1).astype(
            np.float32
        ),
        "visibility": rng.uniform(size=(t, n)) < 0.8,
        "queries_xyt": np.stack(
            [rng.uniform(0, w, n), rng.uniform(0, h, n), rng.integers(0, t, n)], -1
        ).astype(np.float32),
        "fx_fy_cx_cy": np.array([60.0, 62.0, w / 2, h / 2], np.float32),
        "extrinsics_w2c": np.tile(np.eye(4, dtype=np.float32), (t, 1, 1)),
    }
    arrays["visibility"][:, 0] = True
    renamed = {(keys or {}).get(k, k): v for k, v in arrays.items()}
    np.savez(path, **renamed)
    return arrays, frames


def test_tapvid3d_npz(tmp_path):
    arrays, frames = _write_tapvid3d(tmp_path / "clip.npz")
    s = load_tapvid3d_npz(tmp_path / "clip.npz")
    assert s.name == "clip" and s.image_hw == (48, 64)
    assert np.abs(s.frames.astype(int) - frames).max() <= 3
    np.testing.assert_array_equal(s.tracks_xyz, arrays["tracks_XYZ"])
    np.testing.assert_array_equal(s.visibility, arrays["visibility"])
    np.testing.assert_array_equal(s.queries_xyt, arrays["queries_xyt"])
    np.testing.assert_array_equal(s.query_points, arrays["queries_xyt"][:, ::-1])  # (t, y, x)
    np.testing.assert_array_equal(s.extrinsics_w2c, arrays["extrinsics_w2c"])
    np.testing.assert_allclose(s.K(), [[60, 0, 32], [0, 62, 24], [0, 0, 1]])
    # Official evaluation resolution: short side 48 -> 256, factor 16/3; (48, 64) -> (256, round(341.33)).
    assert tapvid3d_eval_scale(48, 64) == ((256, 341), pytest.approx(256 / 48))
    np.testing.assert_allclose(s.eval_intrinsics, arrays["fx_fy_cx_cy"] * (256 / 48), rtol=1e-6)
    # A prediction off by a global factor 2 is exact after median scaling.
    m = s.metrics(arrays["tracks_XYZ"] * 2.0, arrays["visibility"], scaling="median")
    assert m["average_jaccard"][0] == pytest.approx(1.0) and m["occlusion_accuracy"][0] == 1.0
    m = s.metrics(arrays["tracks_XYZ"] * 2.0, arrays["visibility"], scaling="none")
    assert m["average_pts_within_thresh"][0] < 0.5


def test_tapvid3d_npz_variants_and_errors(tmp_path):
    _write_tapvid3d(tmp_path / "a.npz")
    s = load_tapvid3d_npz(tmp_path / "a.npz", decode_frames=False)
    assert s.frames is None and s.image_hw == (48, 64)
    # README spellings (tracks_xyz, intrinsics) are accepted too.
    _write_tapvid3d(tmp_path / "b.npz", keys={"tracks_XYZ": "tracks_xyz", "fx_fy_cx_cy": "intrinsics"})
    assert load_tapvid3d_npz(tmp_path / "b.npz").tracks_xyz.shape == (3, 4, 3)
    # Object arrays of JPEG bytes need allow_pickle.
    _write_tapvid3d(tmp_path / "c.npz", object_jpegs=True)
    with pytest.raises(InputError, match="allow_pickle"):
        load_tapvid3d_npz(tmp_path / "c.npz")
    assert load_tapvid3d_npz(tmp_path / "c.npz", allow_pickle=True).frames.shape == (3, 48, 64, 3)
    np.savez(tmp_path / "d.npz", visibility=np.ones((3, 4), bool))
    with pytest.raises(InputError, match="tracks_XYZ"):
        load_tapvid3d_npz(tmp_path / "d.npz")
    with pytest.raises(InputError, match="not found"):
        load_tapvid3d_npz(tmp_path / "missing.npz")
