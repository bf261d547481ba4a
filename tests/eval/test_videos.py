"""Benchmark videos: fixed query subsets, the synthetic held-out videos and the TAP-Vid / TAPVid-3D
readers' EvalVideo form."""

from __future__ import annotations

import pickle

import numpy as np
import pytest

from gsdit.errors import InputError
from gsdit.eval.videos import (
    check_synth_shape,
    sample_dense_queries,
    synth_seeds,
    synth_videos,
    tapvid3d_files,
    tapvid_videos,
)


def test_queries_are_a_fixed_subset_of_valid_pixels():
    valid = np.zeros((10, 12), bool)
    valid[2:8, 3:9] = True
    a = sample_dense_queries(valid, 20, seed=4)
    np.testing.assert_array_equal(a, sample_dense_queries(valid, 20, seed=4))
    assert len(np.unique(a, axis=0)) == 20 and valid[a[:, 0], a[:, 1]].all()
    assert not np.array_equal(a, sample_dense_queries(valid, 20, seed=5))
    assert len(sample_dense_queries(valid, 1000, seed=4)) == 36
    with pytest.raises(InputError, match="no valid query pixel"):
        sample_dense_queries(np.zeros((3, 3), bool), 5, seed=0)


def test_synth_video_shapes_and_queries():
    v = next(synth_videos((0,), frames=4, size=32, num_queries=40))
    assert v.name == "synth-0" and v.frames.shape == (4, 32, 32, 3) and v.depth.shape == (4, 32, 32)
    assert v.query_xy.shape == (40, 2) and v.gt_xy.shape == (40, 4, 2) and v.gt_xyz.shape == (40, 4, 3)
    np.testing.assert_allclose(v.gt_xy[:, 0], v.query_xy, atol=1e-6)  # query frame 0: the query itself
    assert v.meta == {"seed": 0, "query_frame": 0}


def test_synth_checks():
    assert synth_seeds(None)[0] == 0 and synth_seeds(2) == (0, 1)
    with pytest.raises(InputError, match="--videos"):
        synth_seeds(0)
    with pytest.raises(InputError, match="--frames"):
        check_synth_shape(1, 64)
    with pytest.raises(InputError, match="--size"):
        check_synth_shape(4, 8)


def test_tapvid_videos_from_a_pickle(tmp_path):
    T, n = 3, 4
    rng = np.random.default_rng(0)
    video = (rng.random((T, 16, 20, 3)) * 255).astype(np.uint8)
    pts = rng.uniform(0.1, 0.9, (n, T, 2))
    occ = np.zeros((n, T), bool)
    with open(tmp_path / "t.pkl", "wb") as f:
        pickle.dump({"v0": {"video": video, "points": pts, "occluded": occ}}, f)
    (v,) = list(tapvid_videos(tmp_path / "t.pkl"))
    assert v.name == "v0" and v.frames.shape == (T, 256, 256, 3) and v.depth is None and v.gt_xyz is None
    assert v.raster["target_points"].shape == (n, T, 2)
    np.testing.assert_allclose(v.gt_xy, v.raster["target_points"] + 0.5)


def test_tapvid3d_files(tmp_path):
    with pytest.raises(InputError, match="no TAPVid-3D npz"):
        tapvid3d_files(tmp_path)
    (tmp_path / "b.npz").write_bytes(b"")
    (tmp_path / "a.npz").write_bytes(b"")
    assert [f.name for f in tapvid3d_files(tmp_path)] == ["a.npz", "b.npz"]
    assert tapvid3d_files(tmp_path / "a.npz") == [tmp_path / "a.npz"]
