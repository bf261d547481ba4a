"""TAPVid-3D metrics on hand-built cases whose answers are derived in the comments.

Rules checked (tapnet/tapvid3d/evaluation/metrics.py): a prediction is within δ when
|p̂ − p|² < (δ · z_gt / sqrt(fx·fy))²; every frame counts (no query-frame exclusion); the prediction
is first rescaled by the chosen depth-scaling mode.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from gsdit.errors import InputError
from gsdit.eval.tapvid import THRESHOLDS, compute_tapvid_metrics
from gsdit.eval.tapvid3d import PIXEL_TO_FIXED_METRIC_THRESH, compute_tapvid3d_metrics

F100 = np.array([100.0, 100.0, 128.0, 128.0])  # fx, fy, cx, cy


def _pts(m: dict, d: int) -> np.ndarray:
    return m[f"pts_within_{d}"]


def _one_track_three_depths():
    """1 track, 3 frames on the optical axis: gt z = 1, 2, 3; pred z = 2, 4, 30; all visible; 'n t'."""
    gt = np.zeros((1, 3, 3))
    gt[0, :, 2] = [1.0, 2.0, 3.0]
    pred = np.zeros((1, 3, 3))
    pred[0, :, 2] = [2.0, 4.0, 30.0]
    occ = np.zeros((1, 3), bool)
    return occ, gt, pred


def test_keys_and_shapes_follow_the_official_function():
    occ, gt, pred = _one_track_three_depths()
    m = compute_tapvid3d_metrics(occ, gt, occ, pred, F100)
    assert set(m) == {"occlusion_accuracy", "average_jaccard", "average_pts_within_thresh"} | {
        f"{k}_{d}" for d in THRESHOLDS for k in ("pts_within", "jaccard")
    }
    assert all(v.shape == (1,) for v in m.values())  # unbatched input is one video
    m = compute_tapvid3d_metrics(occ, gt, occ, pred, F100, get_trackwise_metrics=True)
    assert all(v.shape == (1, 1) for v in m.values())


def test_median_and_mean_scaling_hand_derived():
    # median: s = median|gt| / median|pred| = 2 / 4 = 1/2 -> pred z = 1, 2, 15: errors 0, 0, 12; the
    # radius at z=3 is at most 16·3/100 = 0.48, so 2 of 3 within at every δ. Jaccard: TP 2, gt
    # visible 3, FP 1 -> 2/4.
    occ, gt, pred = _one_track_three_depths()
    m = compute_tapvid3d_metrics(occ, gt, occ, pred, F100, scaling="median")
    for d in THRESHOLDS:
        np.testing.assert_allclose(_pts(m, d), [2 / 3])
        np.testing.assert_allclose(m[f"jaccard_{d}"], [0.5])
    np.testing.assert_allclose(m["occlusion_accuracy"], [1.0])
    # mean: s = 2 / 12 = 1/6 -> pred z = 1/3, 2/3, 5: errors 2/3, 4/3, 2 exceed the largest radii
    # 0.16, 0.32, 0.48 -> nothing within. 'none': errors 1, 2, 27 -> nothing within either.
    for scaling in ("mean", "none"):
        m = compute_tapvid3d_metrics(occ, gt, occ, pred, F100, scaling=scaling)
        assert m["average_pts_within_thresh"][0] == 0.0 and m["average_jaccard"][0] == 0.0
    # reproduce_2d: s = z_gt / z_pred per point -> exact.
    m = compute_tapvid3d_metrics(occ, gt, occ, pred, F100, scaling="reproduce_2d")
    assert m["average_jaccard"][0] == 1.0


def test_median_ignores_points_occluded_in_either():
    # Add frame 3: gt (0, 0, 4) visible, pred (0, 0, 1000) predicted occluded. The median over
    # both-visible points is unchanged (s = 1/2); frame 3 then is a gt-visible miss: pts 2/4;
    # jaccard TP 2 / (4 gt visible + 1 FP from frame 2) = 2/5; OA 3/4.
    occ, gt, pred = _one_track_three_depths()
    gt = np.concatenate([gt, [[[0.0, 0.0, 4.0]]]], axis=1)
    pred = np.concatenate([pred, [[[0.0, 0.0, 1000.0]]]], axis=1)
    gt_occ = np.zeros((1, 4), bool)
    pred_occ = gt_occ.copy()
    pred_occ[0, 3] = True
    m = compute_tapvid3d_metrics(gt_occ, gt, pred_occ, pred, F100, scaling="median")
    for d in THRESHOLDS:
        np.testing.assert_allclose(_pts(m, d), [0.5])
        np.testing.assert_allclose(m[f"jaccard_{d}"], [0.4])
    np.testing.assert_allclose(m["occlusion_accuracy"], [0.75])


def test_per_trajectory_and_median_on_queries_use_the_query_frame():
    # per_trajectory, query t=1: s = 2/4 -> as median: 2/3. Query t=2: s = 3/30 -> pred z = 0.2, 0.4,
    # 3: only frame 2 exact -> 1/3. median_on_queries on one track is the same as per_trajectory.
    occ, gt, pred = _one_track_three_depths()
    for t, want in ((1, 2 / 3), (2, 1 / 3)):
        q = np.array([[t, 50.0, 60.0]])
        for scaling in ("per_trajectory", "median_on_queries"):
            m = compute_tapvid3d_metrics(occ, gt, occ, pred, F100, scaling=scaling, query_points=q)
            np.testing.assert_allclose(m["average_pts_within_thresh"], [want], err_msg=scaling)
        q_batched = q[None]  # [1, n, 3] is accepted for unbatched input too
        m = compute_tapvid3d_metrics(
            occ, gt, occ, pred, F100, scaling="per_trajectory", query_points=q_batched
        )
        np.testing.assert_allclose(m["average_pts_within_thresh"], [want])


def test_per_trajectory_scales_each_track_on_its_own():
    # Track k's prediction is s_k · gt with s = 2 and 4: per_trajectory undoes each factor -> exact.
    # median: one global factor from the norms {2|g|, 4|g|} cannot fix both -> at most half within.
    rng = np.random.default_rng(3)
    gt = np.concatenate([rng.normal(0, 0.5, (2, 5, 2)), rng.uniform(2, 4, (2, 5, 1))], -1)
    pred = gt * np.array([2.0, 4.0])[:, None, None]
    occ = np.zeros((2, 5), bool)
    q = np.array([[0.0, 0, 0], [3.0, 0, 0]])
    m = compute_tapvid3d_metrics(occ, gt, occ, pred, F100, scaling="per_trajectory", query_points=q)
    assert m["average_jaccard"][0] == pytest.approx(1.0)
    m = compute_tapvid3d_metrics(occ, gt, occ, pred, F100, scaling="median")
    assert m["pts_within_16"][0] <= 0.5


def test_median_on_queries_differs_from_median():
    # 3 tracks × 4 frames, all gt at (1, 2, 5) (same norm r). pred = 2·gt at each track's query frame,
    # 3·gt elsewhere. median_on_queries: s = r / 2r -> the 3 query points exact, the 9 others 1.5·gt
    # (error 0.5 r ≈ 2.7 m) -> 3/12. median: s = r / 3r -> the 9 others exact -> 9/12.
    gt = np.tile([1.0, 2.0, 5.0], (3, 4, 1))
    q_t = np.array([0, 2, 3])
    pred = 3.0 * gt
    pred[np.arange(3), q_t] = 2.0 * gt[np.arange(3), q_t]
    occ = np.zeros((3, 4), bool)
    q = np.stack([q_t, np.zeros(3), np.zeros(3)], -1).astype(float)
    m = compute_tapvid3d_metrics(occ, gt, occ, pred, F100, scaling="median_on_queries", query_points=q)
    np.testing.assert_allclose(m["average_pts_within_thresh"], [0.25])
    m = compute_tapvid3d_metrics(occ, gt, occ, pred, F100, scaling="median")
    np.testing.assert_allclose(m["average_pts_within_thresh"], [0.75])


def test_depth_proportional_thresholds_use_the_mean_focal_length():
    # fx = 50, fy = 200 -> sqrt(fx·fy) = 100; cx, cy play no part. Both tracks miss by 0.15 m (in x).
    # Track 0 at z = 10: radius δ·0.1 -> δ=1 (0.1) misses, δ ≥ 2 (0.2) hits: [0, 1, 1, 1, 1].
    # Track 1 at z = 1: radius δ·0.01 -> only δ=16 (0.16) hits: [0, 0, 0, 0, 1].
    gt = np.array([[[0.0, 0.0, 10.0]], [[0.0, 0.0, 1.0]]])  # [n=2, t=1, 3]
    pred = gt + [0.15, 0.0, 0.0]
    occ = np.zeros((2, 1), bool)
    want = np.array([[0, 1, 1, 1, 1], [0, 0, 0, 0, 1]], float)
    for intr in ([50.0, 200.0, 0.0, 0.0], [100.0, 100.0, 300.0, -7.0]):
        m = compute_tapvid3d_metrics(occ, gt, occ, pred, intr, get_trackwise_metrics=True, scaling="none")
        got = np.stack([_pts(m, d)[0] for d in THRESHOLDS], -1)
        np.testing.assert_array_equal(got, want)


def test_boundary_distance_is_not_within():
    # f = 1, z = 1 -> radius δ exactly; an error of exactly 1 m is not < 1 but is < 2.
    gt = np.array([[[0.0, 0.0, 1.0]]])
    pred = np.array([[[1.0, 0.0, 1.0]]])
    occ = np.zeros((1, 1), bool)
    m = compute_tapvid3d_metrics(occ, gt, occ, pred, [1.0, 1.0, 0.0, 0.0], scaling="none")
    assert _pts(m, 1)[0] == 0.0 and _pts(m, 2)[0] == 1.0


def test_fixed_metric_thresholds():
    # A 0.05 m error at any depth: radii 0.01, 0.04 miss; 0.16, 0.64, 2.56 hit.
    assert PIXEL_TO_FIXED_METRIC_THRESH == {1: 0.01, 2: 0.04, 4: 0.16, 8: 0.64, 16: 2.56}
    gt = np.array([[[0.0, 0.0, 1.0], [0.0, 0.0, 40.0]]])
    pred = gt + [0.0, 0.05, 0.0]
    occ = np.zeros((1, 2), bool)
    m = compute_tapvid3d_metrics(occ, gt, occ, pred, F100, scaling="none", use_fixed_metric_threshold=True)
    np.testing.assert_array_equal([_pts(m, d)[0] for d in THRESHOLDS], [0, 0, 1, 1, 1])
    np.testing.assert_allclose(m["average_pts_within_thresh"], [0.6])


def test_query_frame_counts_in_3d():
    # Unlike 2D TAP-Vid, the query frame is evaluated: an error only at the query frame shows.
    gt = np.tile([0.0, 0.0, 2.0], (1, 3, 1))
    pred = gt.copy()
    pred[0, 1, 0] = 5.0
    occ = np.zeros((1, 3), bool)
    m = compute_tapvid3d_metrics(occ, gt, occ, pred, F100, scaling="none", query_points=[[1.0, 0, 0]])
    np.testing.assert_allclose(m["average_pts_within_thresh"], [2 / 3])


def _local_case():
    """3 tracks × 2 frames at z = 2: A at x=0, B at x=0.01 (inside the 0.05 m neighbourhood), C at x=1.

    pred A = gt A, pred B = 2·gt B, pred C = gt C; all predicted visible; gt B occluded at frame 1.
    """
    gt = np.zeros((3, 2, 3))
    gt[..., 2] = 2.0
    gt[1, :, 0] = 0.01
    gt[2, :, 0] = 1.0
    pred = gt.copy()
    pred[1] *= 2.0
    gt_occ = np.zeros((3, 2), bool)
    gt_occ[1, 1] = True
    pred_occ = np.zeros((3, 2), bool)
    q = np.zeros((3, 3))
    return gt_occ, gt, pred_occ, pred, q


def test_local_neighborhood_hand_derived():
    # Row A gathers A0, A1, B0, B1 (B is within 0.05 m of A in both frames). A has 2 visible frames and
    # the row 3 visible entries -> weight w = 2/3. Row A is scaled by A's factor 1: A exact, B off by
    # ~2 m. gt-visible weight 3w = 2; hits A0, A1 = 2w -> pts 2/3. FP: B0 (far), B1 (gt occluded) = 2w
    # -> jaccard 2w / (2 + 2w) = 0.4. OA: B1 wrong -> 3/4.
    # Row B gathers the same 4 entries; B has 1 visible frame -> w = 1/3; scaled by B's factor 2/4:
    # B exact, A off by 1 m. gt visible 3w = 1, hits B0 = w -> pts 1/3; FP A0, A1, B1 = 3w = 1 ->
    # jaccard (1/3) / 2 = 1/6; OA 3/4.
    # Row C: C0, C1 alone, weight 1, exact -> 1, 1, 1.
    gt_occ, gt, pred_occ, pred, q = _local_case()
    kw = dict(scaling="local_neighborhood", query_points=q, local_neighborhood_thresh=0.05)
    m = compute_tapvid3d_metrics(gt_occ, gt, pred_occ, pred, F100, get_trackwise_metrics=True, **kw)
    for d in THRESHOLDS:
        np.testing.assert_allclose(_pts(m, d), [2 / 3, 1 / 3, 1.0])
        np.testing.assert_allclose(m[f"jaccard_{d}"], [0.4, 1 / 6, 1.0])
    np.testing.assert_allclose(m["occlusion_accuracy"], [0.75, 0.75, 1.0])
    # Whole-video totals (the official code raises here): hits 4/3 + 1/3 + 2 over gt visible 2 + 1 + 2.
    m = compute_tapvid3d_metrics(gt_occ, gt, pred_occ, pred, F100, **kw)
    assert m["pts_within_4"].shape == (1,)
    np.testing.assert_allclose(m["pts_within_4"], [11 / 15])
    # Per-trajectory on the same data fixes each track by its own factor: every gt-visible point exact.
    m = compute_tapvid3d_metrics(gt_occ, gt, pred_occ, pred, F100, scaling="per_trajectory", query_points=q)
    np.testing.assert_allclose(m["average_pts_within_thresh"], [1.0])
    # A neighbourhood too small to reach B leaves every track alone -> like per-trajectory per track.
    m = compute_tapvid3d_metrics(
        gt_occ,
        gt,
        pred_occ,
        pred,
        F100,
        get_trackwise_metrics=True,
        **{**kw, "local_neighborhood_thresh": 0.005},
    )
    np.testing.assert_allclose(m["pts_within_1"], [1.0, 1.0, 1.0])


def test_reproduce_2d_matches_the_2d_metric():
    # Unproject 2D gt/pred tracks with fx = fy = f at gt / arbitrary pred depths. reproduce_2d moves the
    # prediction along its ray onto the gt depth, so the 3D error is (z/f)·(2D error) and the radius
    # δ·z/f: the 3D test equals the 2D pixel test. 2D TAP-Vid skips the query frame (t = 0 here,
    # mode 'first' = 'strided'), so the 3D call gets frames 1.. only.
    rng = np.random.default_rng(7)
    n, T, f, cx, cy = 6, 9, 180.0, 128.0, 128.0
    gt2 = rng.uniform(0, 256, (n, T, 2))
    pred2 = gt2 + rng.normal(0, 1, (n, T, 1)) * rng.choice([0.5, 3.0, 10.0], (n, 1, 1)) * rng.normal(
        0, 1, (n, T, 2)
    )
    gt_occ = rng.uniform(size=(n, T)) < 0.25
    pred_occ = rng.uniform(size=(n, T)) < 0.25
    z_gt, z_pred = rng.uniform(1, 8, (n, T)), rng.uniform(0.5, 20, (n, T))

    def unproject(uv, z):
        return np.stack([(uv[..., 0] - cx) * z / f, (uv[..., 1] - cy) * z / f, z], -1)

    q = np.stack([np.zeros(n), gt2[:, 0, 1], gt2[:, 0, 0]], -1)
    m2 = compute_tapvid_metrics(q[None], gt_occ[None], gt2[None], pred_occ[None], pred2[None], "first")
    m3 = compute_tapvid3d_metrics(
        gt_occ[:, 1:],
        unproject(gt2, z_gt)[:, 1:],
        pred_occ[:, 1:],
        unproject(pred2, z_pred)[:, 1:],
        [f, f, cx, cy],
        scaling="reproduce_2d",
    )
    for k in m2:
        np.testing.assert_allclose(m3[k], m2[k], rtol=0, atol=1e-12, err_msg=k)
    assert 0.0 < m2["average_jaccard"][0] < 1.0  # a non-trivial case


def test_orders_and_batches_agree():
    rng = np.random.default_rng(11)
    b, n, T = 2, 4, 5
    gt = np.concatenate([rng.normal(0, 1, (b, n, T, 2)), rng.uniform(1, 5, (b, n, T, 1))], -1)
    pred = gt * rng.uniform(0.5, 2, (b, 1, 1, 1)) + rng.normal(0, 0.02, gt.shape)
    go, po = rng.uniform(size=(2, b, n, T)) < 0.2
    q = np.stack([rng.integers(0, T, (b, n)), np.zeros((b, n)), np.zeros((b, n))], -1).astype(float)
    intr = np.array([[120.0, 100.0, 64, 64], [90.0, 90.0, 64, 64]])
    for scaling in ("median", "mean", "median_on_queries", "per_trajectory", "reproduce_2d", "none"):
        batched = compute_tapvid3d_metrics(
            go, gt, po, pred, intr, scaling=scaling, query_points=q, order="b n t"
        )
        swapped = compute_tapvid3d_metrics(
            go.swapaxes(1, 2), gt.swapaxes(1, 2), po.swapaxes(1, 2), pred.swapaxes(1, 2), intr,
            scaling=scaling, query_points=q, order="b t n",
        )  # fmt: skip
        for i in range(b):
            nt = compute_tapvid3d_metrics(
                go[i], gt[i], po[i], pred[i], intr[i], scaling=scaling, query_points=q[i]
            )
            tn = compute_tapvid3d_metrics(
                go[i].T, gt[i].swapaxes(0, 1), po[i].T, pred[i].swapaxes(0, 1), intr[i],
                scaling=scaling, query_points=q[i], order="t n",
            )  # fmt: skip
            for k in nt:
                np.testing.assert_array_equal(tn[k], nt[k])
                np.testing.assert_array_equal(batched[k][i : i + 1], nt[k], err_msg=f"{scaling} {k}")
                np.testing.assert_array_equal(swapped[k][i : i + 1], nt[k])


def test_nan_cases_without_warnings():
    # gt occluded everywhere, pred visible everywhere: no both-visible point -> median factor NaN;
    # pts_within 0/0 = NaN; jaccard 0 / (0 + 3 FP) = 0; OA 0/3.
    gt = np.tile([0.0, 0.0, 2.0], (1, 3, 1))
    gt_occ = np.ones((1, 3), bool)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        m = compute_tapvid3d_metrics(gt_occ, gt, ~gt_occ, gt, F100, scaling="median")
    assert np.isnan(m["pts_within_1"][0]) and np.isnan(m["average_pts_within_thresh"][0])
    assert m["jaccard_1"][0] == 0.0 and m["occlusion_accuracy"][0] == 0.0


def test_bad_arguments():
    occ, gt, pred = _one_track_three_depths()
    with pytest.raises(InputError, match="scaling"):
        compute_tapvid3d_metrics(occ, gt, occ, pred, F100, scaling="max")
    with pytest.raises(InputError, match="query_points"):
        compute_tapvid3d_metrics(occ, gt, occ, pred, F100, scaling="per_trajectory")
    with pytest.raises(InputError, match="unbatched"):
        compute_tapvid3d_metrics(
            occ[None], gt[None], occ[None], pred[None], F100,
            scaling="local_neighborhood", query_points=np.zeros((1, 1, 3)), order="b n t",
        )  # fmt: skip
    with pytest.raises(InputError, match="order"):
        compute_tapvid3d_metrics(occ, gt, occ, pred, F100, order="t n b")
    with pytest.raises(InputError, match="intrinsics"):
        compute_tapvid3d_metrics(occ, gt, occ, pred, [1.0, 2.0])
    with pytest.raises(InputError, match="pred_tracks"):
        compute_tapvid3d_metrics(occ, gt, occ, pred[:, :2], F100)
