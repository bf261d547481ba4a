"""The tracking entry point and its weight-free baselines: init (zero motion) and chained DIS flow."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.ndimage import gaussian_filter

from gsdit.errors import InputError, MethodUnavailable
from gsdit.eval import compute_tapvid_metrics
from gsdit.synth import make_scene, render_scene
from gsdit.synth.groundtruth import dense_tracks, tapvid_arrays
from gsdit.tracking import Tracks, available_methods, track, track_queries
from gsdit.tracking.baselines import sample_bilinear

H, W = 64, 80
K = np.array([[60.0, 0.0, W / 2], [0.0, 60.0, H / 2], [0.0, 0.0, 1.0]])


def _texture(h: int, w: int, seed: int = 0) -> np.ndarray:  # [h, w, 3] uint8, smooth random texture
    rng = np.random.default_rng(seed)
    img = gaussian_filter(rng.random((h, w, 3)), sigma=(2.0, 2.0, 0)) * 4.0 - 1.5
    return (np.clip(img, 0, 1) * 255).astype(np.uint8)


def _panning(T: int = 6, shift: tuple[int, int] = (2, 1)) -> np.ndarray:  # frames of a sliding window
    big = _texture(H + 40, W + 40)
    dx, dy = shift
    return np.stack([big[20 - dy * t : 20 - dy * t + H, 20 - dx * t : 20 - dx * t + W] for t in range(T)])


def test_methods_and_errors():
    assert {"init", "dis", "d3dpt"} <= set(available_methods())
    frames = _panning(3)
    depth = np.ones(frames.shape[:3], np.float32)
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("GSDIT_WEIGHTS", "/nonexistent-weights-dir")
        with pytest.raises(MethodUnavailable, match=r"method 'd3dpt' needs trained weights; none at"):
            track(frames, depth, K)
    assert issubclass(MethodUnavailable, InputError) and issubclass(MethodUnavailable, NotImplementedError)
    with pytest.raises(InputError, match="unknown tracking method 'raft'"):
        track(frames, depth, K, method="raft")
    with pytest.raises(InputError, match="query_frame 5 outside 0..2"):
        track(frames, depth, K, query_frame=5, method="init")
    with pytest.raises(InputError, match="depth must be"):
        track(frames, depth[:, :10], K, method="dis")
    with pytest.raises(InputError, match="frames must be uint8"):
        track(frames.astype(np.float32), depth, K, method="init")


def test_init_is_zero_motion_with_query_depth():
    frames = _panning(4)
    depth = np.random.default_rng(1).uniform(1, 3, frames.shape[:3]).astype(np.float32)
    tr = track(frames, depth, K, query_frame=2, method="init")
    assert isinstance(tr, Tracks) and tr.shape == (4, H, W) and tr.query_frame == 2
    ys, xs = np.meshgrid(np.arange(H) + 0.5, np.arange(W) + 0.5, indexing="ij")
    for t in range(4):
        np.testing.assert_array_equal(tr.xy[t, ..., 0], xs)
        np.testing.assert_array_equal(tr.xy[t, ..., 1], ys)
        np.testing.assert_array_equal(tr.depth[t], depth[2])
    assert tr.visible.all()


def test_dis_follows_a_known_translation_forward_and_backward():
    T, (dx, dy) = 6, (2, 1)
    frames = _panning(T, (dx, dy))  # content moves by (+dx, +dy) px per frame
    depth = np.tile(np.linspace(1.0, 2.0, W, dtype=np.float32), (T, H, 1))
    q = 2
    tr = track(frames, depth, K, query_frame=q, method="dis")
    ys, xs = np.meshgrid(np.arange(H) + 0.5, np.arange(W) + 0.5, indexing="ij")
    inner = (xs > 16) & (xs < W - 16) & (ys > 10) & (ys < H - 10)
    for t in range(T):
        ex, ey = xs + dx * (t - q), ys + dy * (t - q)
        err = np.hypot(tr.xy[t, ..., 0] - ex, tr.xy[t, ..., 1] - ey)
        assert np.median(err[inner]) < 0.25, (t, np.median(err[inner]))
        assert tr.visible[t][inner].mean() > 0.95
        # depth is read (nearest) from frame t's map at the tracked position
        j = np.clip(np.floor(tr.xy[t, ..., 0]).astype(int), 0, W - 1)
        np.testing.assert_array_equal(
            tr.depth[t][inner & tr.visible[t]], depth[t][0, j][inner & tr.visible[t]]
        )
    # points that leave the frame are not visible
    out = (tr.xy[..., 0] < 0) | (tr.xy[..., 0] >= W) | (tr.xy[..., 1] < 0) | (tr.xy[..., 1] >= H)
    assert out.any() and not tr.visible[out].any()


def test_sample_bilinear_is_exact_at_centres_and_linear_between():
    field = np.random.default_rng(2).random((5, 7, 2)).astype(np.float32)
    centres = np.array([[0.5, 0.5], [3.5, 2.5], [6.5, 4.5]])
    np.testing.assert_allclose(sample_bilinear(field, centres), field[[0, 2, 4], [0, 3, 6]], atol=1e-6)
    mid = sample_bilinear(field, np.array([[2.0, 1.5]]))  # halfway between columns 1 and 2 of row 1
    np.testing.assert_allclose(mid[0], 0.5 * (field[1, 1] + field[1, 2]), atol=1e-2)  # cv2: 1/32 steps
    many = sample_bilinear(field, np.tile(centres, (20000, 1)))  # beyond cv2.remap's 32767-point maps
    np.testing.assert_allclose(many[-3:], field[[0, 2, 4], [0, 3, 6]], atol=1e-6)


def test_track_queries_match_dense_tracks():
    frames = _panning(4)
    depth = np.ones(frames.shape[:3], np.float32)
    q_t = np.array([0, 0, 3, 1])
    q_xy = np.array([[10.5, 20.5], [30.25, 11.75], [40.5, 30.5], [5.5, 5.5]])
    sp = track_queries(frames, depth, K, q_t, q_xy, method="init")
    np.testing.assert_allclose(sp.xy, np.repeat(q_xy[:, None], 4, 1), atol=1e-5)  # zero motion, sub-pixel
    sp = track_queries(frames, depth, K, q_t, q_xy, method="dis")
    dense = track(frames, depth, K, query_frame=3, method="dis")
    np.testing.assert_allclose(sp.xy[2], dense.xy[:, 30, 40], atol=1e-4)
    np.testing.assert_array_equal(sp.visible[2], dense.visible[:, 30, 40])


def test_dis_beats_init_on_a_synthetic_scene():
    T, h, w = 10, 96, 128
    scene = make_scene(11, num_frames=T, height=h, width=w)
    r = render_scene(scene)
    gt = dense_tracks(scene, 0)
    rng = np.random.default_rng(0)
    pix = np.stack([rng.integers(0, h, 400), rng.integers(0, w, 400)], -1)
    g = tapvid_arrays(gt, pix)
    aj = {}
    for method in ("init", "dis"):
        p = tapvid_arrays(track(r.rgb, r.depth, r.K[0], 0, method=method), pix)
        m = compute_tapvid_metrics(
            g["query_points"][None],
            g["occluded"][None],
            g["target_points"][None],
            p["occluded"][None],
            p["target_points"][None],
            "first",
        )
        aj[method] = float(m["average_jaccard"][0])
    assert aj["dis"] > aj["init"] + 0.15, aj
