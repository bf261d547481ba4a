"""export_ply_sequence: one 3DGS .ply per frame that reads back as field.frame(t), plus index.json."""

from __future__ import annotations

import json

import numpy as np
import pytest

from gsdit.errors import InputError
from gsdit.field import export_ply_sequence, from_depth, read_ply
from gsdit.field.ply import PLY_PROPERTIES, SH_C0

T, H, W = 4, 10, 14
K = np.array([[18.0, 0.0, W / 2], [0.0, 18.0, H / 2], [0.0, 0.0, 1.0]])


def _field():
    rng = np.random.default_rng(0)
    depth = rng.uniform(1, 3, (T, H, W)).astype(np.float32)
    depth[2, :3] = 0  # not alive: fewer Gaussians in frame 2
    return from_depth(rng.integers(0, 256, (T, H, W, 3), dtype=np.uint8), depth, K, opacity=0.7)


def _rotation(axis, deg):
    a = np.deg2rad(deg)
    x, y, z = np.asarray(axis, float) / np.linalg.norm(axis)
    k = np.array([[0, -z, y], [z, 0, -x], [-y, x, 0]])
    return np.eye(3) + np.sin(a) * k + (1 - np.cos(a)) * k @ k


def _quat_to_matrix(q):
    w, x, y, z = q / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def test_every_frame_reads_back_as_the_field_frame(tmp_path):
    f = _field()
    paths = export_ply_sequence(f, tmp_path / "seq", fps=12.5)
    assert [p.name for p in paths] == [f"frame_{t:05d}.ply" for t in range(T)]
    for t, p in enumerate(paths):
        g, cols = f.frame(t), read_ply(p)
        assert len(cols["x"]) == len(g.means) == int(f.alive[t].sum())
        np.testing.assert_array_equal(np.stack([cols["x"], cols["y"], cols["z"]], -1), g.means)
        rgb = 0.5 + SH_C0 * np.stack([cols[f"f_dc_{i}"] for i in range(3)], -1)
        np.testing.assert_allclose(rgb, g.colors, atol=1e-6)
        np.testing.assert_allclose(1 / (1 + np.exp(-cols["opacity"])), 0.7, atol=1e-6)
        np.testing.assert_array_equal(cols["rot_0"], 1.0)
    index = json.loads((tmp_path / "seq" / "index.json").read_text())
    assert index["format"] == "gsdit-ply-sequence" and index["coordinates"] == "camera"
    assert [e["file"] for e in index["frames"]] == [p.name for p in paths]
    assert [e["count"] for e in index["frames"]] == [int(a.sum()) for a in f.alive]
    assert index["fps"] == 12.5 and index["image_size"] == [H, W] and index["source"] == "depth"
    np.testing.assert_array_equal(index["K"], K)
    assert index["properties"] == list(PLY_PROPERTIES) == list(read_ply(paths[0]))
    assert not [p for p in (tmp_path / "seq").iterdir() if ".partial" in p.name]


def test_world_coordinates_with_poses(tmp_path):
    """With camera-to-world poses the points are world points, rotated like the camera."""
    f = _field()
    c2w = np.stack([np.eye(4)] * T)
    for t in range(T):
        c2w[t, :3, :3] = _rotation([0.2, 1, 0.1], 25 * t + 100 * (t == 3))
        c2w[t, :3, 3] = [0.3 * t, -0.1, 0.05 * t]
    paths = export_ply_sequence(f, tmp_path / "seq", frames=[3, 1], c2w=c2w)
    assert [p.name for p in paths] == ["frame_00003.ply", "frame_00001.ply"]
    for t, p in zip([3, 1], paths, strict=True):
        cols = read_ply(p)
        world = np.stack([cols["x"], cols["y"], cols["z"]], -1)
        expect = f.frame(t).means.astype(np.float64) @ c2w[t, :3, :3].T + c2w[t, :3, 3]
        np.testing.assert_allclose(world, expect, atol=1e-5)
        q = np.array([cols[f"rot_{i}"][0] for i in range(4)], np.float64)
        np.testing.assert_allclose(_quat_to_matrix(q), c2w[t, :3, :3], atol=1e-6)
    index = json.loads((tmp_path / "seq" / "index.json").read_text())
    assert index["coordinates"] == "world" and "fps" not in index
    assert [e["t"] for e in index["frames"]] == [3, 1]


def test_bad_arguments(tmp_path):
    f = _field()
    with pytest.raises(InputError, match="frames"):
        export_ply_sequence(f, tmp_path, frames=[T])
    with pytest.raises(InputError, match="c2w"):
        export_ply_sequence(f, tmp_path, c2w=np.eye(4)[None])
    with pytest.raises(InputError, match="fps"):
        export_ply_sequence(f, tmp_path, fps=0)
    assert not list(tmp_path.iterdir())
