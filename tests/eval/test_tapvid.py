"""TAP-Vid 2D metrics on hand-built cases whose answers are derived in the comments.

The official rules being checked (tapnet/tapvid/evaluation_datasets.py): within δ means squared distance
strictly below δ²; 'first' evaluates frames after the query frame, 'strided' all frames but the query
frame; jaccard_δ = TP / (#gt visible + FP) with FP = pred visible ∧ (gt occluded ∨ not within δ);
0/0 gives NaN.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from gsdit.errors import InputError
from gsdit.eval.tapvid import (
    THRESHOLDS,
    compute_tapvid_metrics,
    continuous_to_raster,
    evaluation_mask,
    raster_to_continuous,
)

KEYS = (
    ["occlusion_accuracy"]
    + [k for d in THRESHOLDS for k in (f"pts_within_{d}", f"jaccard_{d}")]
    + ["average_jaccard", "average_pts_within_thresh"]
)


def _case_two_tracks():
    """1 video, 2 tracks, 5 frames, all coordinates exact in binary floating point.

    Track 0: query t=0, gt visible everywhere at (100, 100); pred visible, off by 0, 1, 2, 5 (a 3-4-5
    triangle) and 16 px in frames 0..4.
    Track 1: query t=2, gt occluded in frames 0, 1 and 4, visible in 2, 3; pred exact everywhere,
    occluded only in frame 0.
    """
    T = 5
    gt = np.full((1, 2, T, 2), 100.0)
    pred = gt.copy()
    pred[0, 0, :, 0] += [0.0, 1.0, 2.0, 3.0, 16.0]
    pred[0, 0, 3, 1] += 4.0  # frame 3: offset (3, 4) -> distance 5
    gt_occ = np.zeros((1, 2, T), bool)
    gt_occ[0, 1, [0, 1, 4]] = True
    pred_occ = np.zeros((1, 2, T), bool)
    pred_occ[0, 1, 0] = True
    query = np.array([[[0.0, 100.0, 100.0], [2.0, 100.0, 100.0]]])
    return query, gt_occ, gt, pred_occ, pred


def test_returns_official_keys_and_shapes():
    q, go, g, po, p = _case_two_tracks()
    m = compute_tapvid_metrics(q, go, g, po, p, "first")
    assert list(m) == KEYS
    assert all(v.shape == (1,) and v.dtype == np.float64 for v in m.values())
    mt = compute_tapvid_metrics(q, go, g, po, p, "first", get_trackwise_metrics=True)
    assert list(mt) == KEYS
    assert all(v.shape == (1, 2) for v in mt.values())


def test_first_mode_hand_derived():
    # 'first' evaluates track 0 at frames 1-4 (distances 1, 2, 5, 16) and track 1 at frames 3, 4.
    # Track 0 hits (strict <): δ=1: none (1 is not < 1); δ=2: {1}; δ=4: {1, 2}; δ=8: {1, 2, 5};
    # δ=16: {1, 2, 5} (16 is not < 16)  ->  h0 = [0, 1, 2, 3, 3].
    # Track 1: frame 3 gt visible + pred visible + exact -> TP at every δ; frame 4 gt occluded but
    # predicted visible -> a false positive, and an occlusion error.
    # Video: 6 evaluated points; OA = (4 + 1) / 6. gt visible evaluated = 5; hits = h0 + 1.
    # FP = (4 - h0) + 1; jaccard = hits / (5 + FP).
    q, go, g, po, p = _case_two_tracks()
    m = compute_tapvid_metrics(q, go, g, po, p, "first")
    h = np.array([1, 2, 3, 4, 4])
    fp = np.array([5, 4, 3, 2, 2])
    np.testing.assert_allclose(m["occlusion_accuracy"], [5 / 6])
    for i, d in enumerate(THRESHOLDS):
        np.testing.assert_allclose(m[f"pts_within_{d}"], [h[i] / 5])
        np.testing.assert_allclose(m[f"jaccard_{d}"], [h[i] / (5 + fp[i])])
    np.testing.assert_allclose(m["average_pts_within_thresh"], [np.mean(h / 5)])
    np.testing.assert_allclose(m["average_jaccard"], [np.mean(h / (5 + fp))])


def test_strided_mode_counts_frames_before_the_query():
    # 'strided' evaluates track 1 at frames 0, 1, 3, 4 (all but its query frame 2), track 0 as before.
    # Track 1, frame 0: gt occ + pred occ -> OA right, no FP; frame 1: gt occ + pred visible -> OA wrong,
    # FP; frame 3: TP; frame 4: FP, OA wrong.  OA = (4 + 2) / 8. gt visible evaluated is still 5, so
    # pts_within is unchanged; FP = (4 - h0) + 2.
    q, go, g, po, p = _case_two_tracks()
    m = compute_tapvid_metrics(q, go, g, po, p, "strided")
    h = np.array([1, 2, 3, 4, 4])
    fp = np.array([6, 5, 4, 3, 3])
    np.testing.assert_allclose(m["occlusion_accuracy"], [6 / 8])
    for i, d in enumerate(THRESHOLDS):
        np.testing.assert_allclose(m[f"pts_within_{d}"], [h[i] / 5])
        np.testing.assert_allclose(m[f"jaccard_{d}"], [h[i] / (5 + fp[i])])


def test_strided_excludes_the_query_frame_itself():
    # One track queried at t=2 whose only error is at the query frame: excluded in both modes.
    T = 4
    gt = np.zeros((1, 1, T, 2))
    pred = gt.copy()
    pred[0, 0, 2] = [50.0, 0.0]
    occ = np.zeros((1, 1, T), bool)
    q = np.array([[[2.0, 0.0, 0.0]]])
    for mode in ("first", "strided"):
        m = compute_tapvid_metrics(q, occ, gt, occ, pred, mode)
        assert m["average_jaccard"][0] == 1.0 and m["occlusion_accuracy"][0] == 1.0


def test_trackwise_hand_derived():
    # Track 0 (first): OA 4/4, pts = h0/4, jaccard = h0 / (4 + 4 - h0).
    # Track 1 (first): frames 3, 4: OA 1/2; pts 1/1; jaccard TP 1 / (1 + 1 FP) = 1/2.
    q, go, g, po, p = _case_two_tracks()
    m = compute_tapvid_metrics(q, go, g, po, p, "first", get_trackwise_metrics=True)
    h0 = np.array([0, 1, 2, 3, 3])
    np.testing.assert_allclose(m["occlusion_accuracy"], [[1.0, 0.5]])
    for i, d in enumerate(THRESHOLDS):
        np.testing.assert_allclose(m[f"pts_within_{d}"], [[h0[i] / 4, 1.0]])
        np.testing.assert_allclose(m[f"jaccard_{d}"], [[h0[i] / (8 - h0[i]), 0.5]])
    np.testing.assert_allclose(m["average_jaccard"], [[np.mean(h0 / (8 - h0)), 0.5]])


def test_nan_when_no_visible_ground_truth():
    # Query at t=0, gt occluded in every later frame. pts_within: 0 / 0 = NaN.
    # Pred occluded everywhere: jaccard 0 / (0 + 0) = NaN, OA 3/3.
    # Pred visible in one frame: jaccard 0 / (0 + 1 FP) = 0, OA 2/3.
    T = 4
    gt = np.zeros((1, 1, T, 2))
    gt_occ = np.ones((1, 1, T), bool)
    gt_occ[0, 0, 0] = False
    q = np.zeros((1, 1, 3))
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the NaN comes without a RuntimeWarning
        m = compute_tapvid_metrics(q, gt_occ, gt, np.ones_like(gt_occ), gt, "first")
    assert np.isnan(m["pts_within_1"][0]) and np.isnan(m["jaccard_16"][0])
    assert np.isnan(m["average_jaccard"][0]) and np.isnan(m["average_pts_within_thresh"][0])
    assert m["occlusion_accuracy"][0] == 1.0
    pred_occ = np.ones_like(gt_occ)
    pred_occ[0, 0, 2] = False
    m = compute_tapvid_metrics(q, gt_occ, gt, pred_occ, gt, "first")
    assert np.isnan(m["pts_within_4"][0])
    assert m["jaccard_4"][0] == 0.0 and m["average_jaccard"][0] == 0.0
    np.testing.assert_allclose(m["occlusion_accuracy"], [2 / 3])


def test_nan_when_query_is_the_last_frame_in_first_mode():
    # 'first' with the query at the last frame evaluates nothing: every metric is 0/0.
    T = 3
    gt = np.zeros((1, 1, T, 2))
    occ = np.zeros((1, 1, T), bool)
    q = np.array([[[T - 1, 0.0, 0.0]]])
    m = compute_tapvid_metrics(q, occ, gt, occ, gt, "first")
    assert all(np.isnan(v[0]) for v in m.values())
    m = compute_tapvid_metrics(q, occ, gt, occ, gt, "strided")  # strided still has frames 0, 1
    assert m["average_jaccard"][0] == 1.0


def test_query_frame_is_rounded_half_to_even():
    # T=4, 'first'; pred wrong (50 px) in frame 2 only. A query at t=q evaluates frames > round(q):
    # q=1.5 and q=2.5 both round to 2 -> only frame 3 -> pts 1; q=1.4 -> 1 -> frames 2, 3 -> pts 1/2;
    # q=2.6 -> 3 -> nothing -> NaN.
    T = 4
    gt = np.zeros((1, 1, T, 2))
    pred = gt.copy()
    pred[0, 0, 2, 0] = 50.0
    occ = np.zeros((1, 1, T), bool)
    expected = {1.5: 1.0, 2.5: 1.0, 1.4: 0.5}
    for t, want in expected.items():
        m = compute_tapvid_metrics(np.array([[[t, 0.0, 0.0]]]), occ, gt, occ, pred, "first")
        assert m["pts_within_16"][0] == want, t
    m = compute_tapvid_metrics(np.array([[[2.6, 0.0, 0.0]]]), occ, gt, occ, pred, "first")
    assert np.isnan(m["pts_within_16"][0])


def test_batch_is_per_video():
    rng = np.random.default_rng(0)
    b, n, T = 3, 4, 6
    gt = rng.uniform(0, 256, (b, n, T, 2))
    pred = gt + rng.normal(0, 5, gt.shape)
    go = rng.uniform(size=(b, n, T)) < 0.3
    po = rng.uniform(size=(b, n, T)) < 0.3
    q = np.stack([rng.integers(0, T, (b, n)), rng.uniform(0, 256, (b, n)), rng.uniform(0, 256, (b, n))], -1)
    for mode in ("first", "strided"):
        m = compute_tapvid_metrics(q, go, gt, po, pred, mode)
        for i in range(b):
            one = compute_tapvid_metrics(
                q[i : i + 1], go[i : i + 1], gt[i : i + 1], po[i : i + 1], pred[i : i + 1], mode
            )
            for k in KEYS:
                np.testing.assert_array_equal(m[k][i : i + 1], one[k])


def test_accepts_01_integers_and_torch_tensors():
    torch = pytest.importorskip("torch")
    q, go, g, po, p = _case_two_tracks()
    ref = compute_tapvid_metrics(q, go, g, po, p, "strided")
    alt = compute_tapvid_metrics(
        torch.from_numpy(q),
        go.astype(np.int64),
        torch.from_numpy(g),
        torch.from_numpy(po),
        p.astype(np.float32),
        "strided",
    )
    for k in KEYS:
        np.testing.assert_allclose(alt[k], ref[k])


def test_bad_input_is_rejected():
    q, go, g, po, p = _case_two_tracks()
    with pytest.raises(InputError, match="query_mode"):
        compute_tapvid_metrics(q, go, g, po, p, "last")
    with pytest.raises(ValueError, match="pred_tracks"):  # InputError is a ValueError, as official
        compute_tapvid_metrics(q, go, g, po, p[:, :, :4], "first")
    with pytest.raises(InputError, match="query_points"):
        compute_tapvid_metrics(q[:, :1], go, g, po, p, "first")
    with pytest.raises(InputError, match="frame index"):
        compute_tapvid_metrics(q + [[[5.0, 0, 0]]], go, g, po, p, "first")
    with pytest.raises(InputError, match="boolean"):
        compute_tapvid_metrics(q, go, g, po * 0.5, p, "first")


def test_evaluation_mask():
    q = np.array([[[1.0, 0, 0], [3.0, 0, 0]]])
    np.testing.assert_array_equal(evaluation_mask(q, 4, "first")[0], [[0, 0, 1, 1], [0, 0, 0, 0]])
    np.testing.assert_array_equal(evaluation_mask(q, 4, "strided")[0], [[1, 0, 1, 1], [1, 1, 1, 0]])


def test_raster_continuous_conversions():
    # Same resolution: raster pixel centres are integers, gsdit's are at +0.5.
    np.testing.assert_allclose(continuous_to_raster([0.5, 0.5]), [0.0, 0.0])
    np.testing.assert_allclose(raster_to_continuous([0.0, 255.0]), [0.5, 255.5])
    # A (H, W) = (512, 1024) image: continuous (10.5, 20.5) is raster (10, 20) there; the official
    # rescaling multiplies by 256/1024 in x and 256/512 in y -> (2.5, 10.0).
    r = continuous_to_raster(np.array([[10.5, 20.5]]), image_hw=(512, 1024))
    np.testing.assert_allclose(r, [[2.5, 10.0]])
    np.testing.assert_allclose(raster_to_continuous(r, image_hw=(512, 1024)), [[10.5, 20.5]])
    rng = np.random.default_rng(1)
    xy = rng.uniform(0, 300, (5, 7, 2))
    back = raster_to_continuous(continuous_to_raster(xy, image_hw=(300, 200)), image_hw=(300, 200))
    np.testing.assert_allclose(back, xy, atol=1e-12)
    with pytest.raises(InputError):
        continuous_to_raster(xy, image_hw=(0, 10))
