"""Depth completion (gsdit.depth.complete): edges filled from the far side, smooth surfaces within tight
error, untouched measurements, empty frames, shapes; and on the real 7-Scenes depth against nearest fill."""

from __future__ import annotations

import numpy as np
import pytest
from paths import DATA, load_benchmark

from gsdit.depth.complete import complete_depth
from gsdit.errors import InputError


def step_edge(H: int = 24, W: int = 64, edge: int = 32) -> np.ndarray:
    """A near surface (1 m) left of column ``edge``, a far one (2 m) from it on."""
    d = np.full((H, W), 2.0, np.float32)
    d[:, :edge] = 1.0
    return d


@pytest.mark.parametrize("width", [1, 2, 3, 4])
def test_step_edge_hole_is_filled_from_the_far_side(width):
    """A sensor's boundary hole (the projector's shadow on the background) belongs to the background."""
    d = step_edge()
    hole = np.zeros(d.shape, bool)
    hole[:, 32 : 32 + width] = True
    filled, mask = complete_depth(np.where(hole, 0, d).astype(np.float32))
    np.testing.assert_array_equal(mask, hole)
    np.testing.assert_array_equal(filled[hole], 2.0)  # the far side, not a blend and not the near side
    np.testing.assert_array_equal(filled[~hole], d[~hole])


def test_step_edge_band_across_the_edge_is_never_a_blend():
    """A hole straddling the edge: every filled value is one of the two surfaces, the far one nearest it."""
    d = step_edge()
    hole = np.zeros(d.shape, bool)
    hole[:, 30:36] = True
    filled, _ = complete_depth(np.where(hole, 0, d).astype(np.float32))
    assert set(np.unique(filled[hole])) <= {1.0, 2.0}
    assert np.all(filled[:, 32:36] == 2.0)


def test_plane_with_random_holes_is_filled_within_tight_error():
    H, W = 60, 80
    yy, xx = np.mgrid[0:H, 0:W].astype(np.float32)
    plane = 2.0 + 0.004 * xx + 0.002 * yy  # a slanted surface, 0.2-0.4 % of depth per pixel
    rng = np.random.default_rng(0)
    hole = rng.random((H, W)) < 0.2
    hole[20:30, 30:42] = True  # and one larger hole
    filled, mask = complete_depth(np.where(hole, 0, plane).astype(np.float32))
    np.testing.assert_array_equal(mask, hole)
    rel = np.abs(filled - plane)[hole] / plane[hole]
    assert np.median(rel) < 2e-3 and rel.max() < 1.5e-2
    np.testing.assert_array_equal(filled[~hole], plane[~hole].astype(np.float32))


def test_all_valid_is_unchanged_and_empty_frame_stays_empty():
    rng = np.random.default_rng(1)
    d = rng.uniform(0.5, 4.0, (3, 16, 20)).astype(np.float32)
    filled, mask = complete_depth(d)
    np.testing.assert_array_equal(filled, d)
    assert mask.dtype == bool and mask.shape == d.shape and not mask.any()
    d[1] = 0  # a frame without any measurement
    d[2, 4:8, 5:9] = np.nan  # holes: non-finite counts as missing too
    d[2, 0, 0] = -1.0
    filled, mask = complete_depth(d)
    assert np.all(filled[1] == 0) and not mask[1].any()  # nothing to grow from
    assert np.all(np.isfinite(filled[2]) & (filled[2] > 0))
    assert mask[2].sum() == 17 and mask[2, 0, 0] and mask[2, 5, 6]
    np.testing.assert_array_equal(filled[0], d[0])


def test_shapes_hw_and_thw_agree():
    d = step_edge()
    d[:, 32:34] = 0
    d[5, 5] = 0
    one, m1 = complete_depth(d)
    many, m3 = complete_depth(np.stack([d, d]))
    assert one.shape == d.shape and m1.shape == d.shape and many.shape == (2, *d.shape)
    np.testing.assert_array_equal(many[1], one)
    np.testing.assert_array_equal(m3[0], m1)
    assert one.dtype == np.float32
    rgb = np.zeros((*d.shape, 3), np.uint8)
    with_rgb, _ = complete_depth(d, rgb)  # uniform colour: the weights change nothing
    np.testing.assert_array_equal(with_rgb, one)
    with pytest.raises(InputError, match="rgb"):
        complete_depth(d, rgb[:, :10])
    with pytest.raises(InputError, match="depth"):
        complete_depth(np.zeros((2, 2, 2, 2), np.float32))


def test_input_is_not_modified():
    d = step_edge()
    d[:, 32:34] = 0
    before = d.copy()
    complete_depth(d)
    np.testing.assert_array_equal(d, before)


# ---------------------------------------------------------------------------------------------------------
# real data


@pytest.fixture(scope="module")
def bench():
    return load_benchmark("depth_completion")


def test_7scenes_completion_covers_everything_and_beats_nearest_fill(bench):
    folder = DATA / "rgbd-7scenes"
    if not (folder / "frame-000000.depth.png").is_file():
        pytest.skip(f"real data not found at {folder}")
    from gsdit.io.rgbd import load_rgbd_folder

    clip = load_rgbd_folder(folder, max_frames=3, stride=30)
    filled, mask = complete_depth(clip.depth)
    assert np.all(np.isfinite(filled) & (filled > 0))  # 100 % covered
    assert 0.03 < mask.mean() < 0.25 and np.array_equal(mask, clip.depth == 0)
    # Hide measured pixels as the benchmark does (sensor-like: 5 % at random + the far side of edges).
    rng = np.random.default_rng(0)
    ours, nearest, truth = [], [], []
    for d in clip.depth:
        valid = d > 0
        band, far = bench.edge_band(d, valid)
        hidden = (valid & (rng.random(d.shape) < 0.05)) | far
        sub = np.where(hidden, 0, d).astype(np.float32)
        ours.append(complete_depth(sub)[0][hidden])
        nearest.append(bench.nearest_fill(sub)[hidden])
        truth.append(d[hidden])
    ours, nearest, truth = map(np.concatenate, (ours, nearest, truth))
    err_ours, err_nn = np.abs(ours - truth).mean(), np.abs(nearest - truth).mean()
    assert err_ours < 0.5 * err_nn, (err_ours, err_nn)
    assert np.median(np.abs(ours - truth) / truth) <= np.median(np.abs(nearest - truth) / truth)
