"""The compact field file (gsdit.field.storage): round trips within tolerance, sizes, both layouts."""

from __future__ import annotations

import numpy as np
import pytest

from gsdit.field import PseudoGaussianField, from_depth, from_tracks, load_field, save_field
from gsdit.tracking import Tracks

T, H, W = 5, 12, 20
K = np.array([[30.0, 0.0, W / 2], [0.0, 32.0, H / 2], [0.0, 0.0, 1.0]])


def _frames(rng, T=T, H=H, W=W) -> np.ndarray:
    return rng.integers(0, 256, (T, H, W, 3), dtype=np.uint8)


def _track_field(rng, T=T, H=H, W=W, K=K, query=0) -> PseudoGaussianField:
    """Dense tracks of a synthetic motion: a rotation, a drift and a wobble, depth changing over time."""
    ts = np.arange(T, dtype=np.float32)[:, None, None]
    gy, gx = np.mgrid[0:H, 0:W].astype(np.float32) + 0.5
    a = 0.01 * (ts - query)
    x = (gx - W / 2) * np.cos(a) - (gy - H / 2) * np.sin(a) + W / 2 + 1.7 * (ts - query) + np.sin(gy / 3 + ts)
    y = (gx - W / 2) * np.sin(a) + (gy - H / 2) * np.cos(a) + H / 2 - 0.6 * (ts - query)
    depth = (rng.uniform(1, 4, (1, H, W)) * (1 + 0.05 * ts)).astype(np.float32)
    visible = rng.random((T, H, W)) > 0.2
    xy = np.stack([x, y], -1).astype(np.float32)
    tracks = Tracks(xy=xy, depth=depth, visible=visible, query_frame=query, K=K)
    return from_tracks(tracks, _frames(rng, T, H, W), keep_occluded=False)


def _project(P: np.ndarray, K: np.ndarray) -> np.ndarray:
    q = P.astype(np.float64) @ np.asarray(K, np.float64).T
    return q[:, :2] / q[:, 2:3]


def assert_round_trip(f: PseudoGaussianField, g: PseudoGaussianField, every: int = 1) -> None:
    """g is f within the compact file's promise: 1/32 px and 0.1 % depth, exact structure and uint8 colours
    (positions of every ``every``-th alive entry)."""
    assert g.image_size == f.image_size and g.source == f.source
    np.testing.assert_array_equal(g.K, f.K)
    for name in ("alive", "reference"):
        a, b = getattr(f, name), getattr(g, name)
        assert (a is None) == (b is None), name
        if a is not None:
            np.testing.assert_array_equal(b, a)
    for name in ("scales", "opacities", "footprint"):
        a, b = getattr(f, name), getattr(g, name)
        if a is not None:
            np.testing.assert_array_equal(b, a)
    alive = np.ones(f.positions.shape[:2], bool) if f.alive is None else f.alive
    P, Q = f.positions[alive][::every], g.positions[alive][::every]
    front = P[:, 2] > 1e-3
    np.testing.assert_array_equal(Q[~front], P[~front])  # the exact side list
    assert np.abs(_project(Q[front], f.K) - _project(P[front], f.K)).max() <= 1 / 32
    assert (np.abs(Q[front, 2] - P[front, 2]) / P[front, 2]).max() <= 1e-3
    assert not np.any(g.positions[~alive])  # not stored: read back as 0
    if f.colors.ndim == 2:
        np.testing.assert_array_equal(g.colors, f.colors)
    else:
        np.testing.assert_array_equal(g.colors[alive], f.colors[alive])


def _round_trip(f, path):
    save_field(f, path)
    with np.load(path) as z:
        assert str(z["format"]) == "gsdit-field" and int(z["version"]) == 2
        keys = {k: z[k].dtype for k in z.files}
    return load_field(path), keys


def test_depth_field_round_trip(tmp_path):
    rng = np.random.default_rng(0)
    depth = rng.uniform(0.5, 30, (T, H, W)).astype(np.float32)
    depth[1, 2:4, 3:9] = 0  # no depth: not alive
    f = from_depth(_frames(rng), depth, K)
    g, keys = _round_trip(f, tmp_path / "field.npz")
    assert_round_trip(f, g)
    assert "disp" not in keys  # a depth field's points lie on their own pixels' rays
    assert keys["colors"] == np.uint8 and keys["w"] == np.float16


def test_track_field_round_trip(tmp_path):
    f = _track_field(np.random.default_rng(1), query=2)
    g, keys = _round_trip(f, tmp_path / "field.npz")
    assert_round_trip(f, g)
    assert keys["disp"] == np.int16
    a, b = f.frame(1, time=1.5), g.frame(1, time=1.5)  # interpolated frames agree too
    assert np.abs(_project(b.means, K) - _project(a.means, K)).max() <= 1 / 32


def test_multi_reference_field_round_trip(tmp_path):
    """Four single-reference fields along N, each alive on about a quarter of its entries."""
    rng = np.random.default_rng(2)
    parts = [_track_field(rng, query=q) for q in (0, 1, 3, 4)]
    alive = [p.alive & (rng.random(p.alive.shape) < 0.25) for p in parts]
    cat = lambda name: np.concatenate([getattr(p, name) for p in parts], 0)  # noqa: E731
    f = PseudoGaussianField(
        positions=np.concatenate([p.positions for p in parts], 1),
        colors=cat("colors"),
        scales=cat("scales"),
        opacities=cat("opacities"),
        K=K,
        image_size=(H, W),
        source="tracks",
        alive=np.concatenate(alive, 1),
        reference=cat("reference"),
        footprint=cat("footprint"),
    )
    g, _ = _round_trip(f, tmp_path / "field.npz")
    assert_round_trip(f, g)
    assert g.references == [0, 1, 3, 4]


def test_field_without_alive_and_float_colours(tmp_path):
    """No alive mask: every entry is stored and alive stays None; float colours are float16 ([T,N,3])."""
    rng = np.random.default_rng(3)
    f = from_depth(rng.random((T, H, W, 3)).astype(np.float32), rng.uniform(1, 2, (T, H, W)), K)
    f = f.with_(alive=None)
    g, keys = _round_trip(f, tmp_path / "field.npz")
    assert g.alive is None and "alive_bits" not in keys
    assert keys["colors"] == np.float16
    np.testing.assert_allclose(g.colors, f.colors, atol=2.5e-4)
    assert_round_trip(f.with_(colors=g.colors), g)
    h = f.with_(colors=f.colors[0])  # [N,3] float colours: float32, exact
    g2, keys2 = _round_trip(h, tmp_path / "f2.npz")
    assert keys2["colors"] == np.float32
    np.testing.assert_array_equal(g2.colors, h.colors)


def test_points_behind_the_camera_and_far_moves_are_exact(tmp_path):
    """Entries that the projection cannot hold go to the exact list: behind the camera, at z = 0, beyond
    the displacement range, and farther than float16 can hold."""
    f = _track_field(np.random.default_rng(4))
    P = f.positions.copy()
    alive = f.alive.copy()
    P[1, 0] = [0.3, -0.2, -1.5]  # behind
    P[2, 1] = [0.1, 0.1, 0.0]  # in the camera plane
    P[3, 2] = [500.0, 0.0, 1.0]  # projects ~15000 px away
    P[4, 3] = [0.0, 0.0, 1e5]  # beyond float16
    alive[1:5, :4] = True
    f = f.with_(positions=P, alive=alive)
    g, keys = _round_trip(f, tmp_path / "field.npz")
    assert_round_trip(f, g)
    for t, n in [(1, 0), (2, 1), (3, 2), (4, 3)]:
        np.testing.assert_array_equal(g.positions[t, n], P[t, n])
    assert len(keys) and g.positions.dtype == np.float32


def test_compact_false_writes_the_design_layout_and_old_files_load(tmp_path):
    f = _track_field(np.random.default_rng(5))
    save_field(f, tmp_path / "old.npz", compact=False)
    with np.load(tmp_path / "old.npz") as z:
        design = {"positions", "colors", "scales", "opacities", "K", "image_size", "source", "alive"}
        assert design <= set(z.files)
        assert "format" not in z.files
        assert z["positions"].dtype == np.float32 and z["positions"].shape == f.positions.shape
        assert z["colors"].dtype == np.float32
    g = load_field(tmp_path / "old.npz")
    np.testing.assert_array_equal(g.positions, f.positions)
    # a file of the 0.1 layout, written without save_field: the DESIGN.md arrays only
    np.savez(
        tmp_path / "v1.npz",
        positions=f.positions,
        colors=f.colors,
        scales=f.scales,
        opacities=f.opacities,
        K=f.K,
        image_size=np.asarray(f.image_size),
        source=np.asarray("tracks"),
    )
    h = load_field(tmp_path / "v1.npz")
    np.testing.assert_array_equal(h.positions, f.positions)
    assert h.alive is None and h.reference is None


@pytest.mark.parametrize("kind", ["depth", "tracks"])
def test_size_of_49_frames_at_320x512(tmp_path, kind):
    """49 frames of 320x512 (202 MB in the DESIGN.md layout) fit in 60 MB, for both builders."""
    T_, H_, W_ = 49, 320, 512
    K_ = np.array([[420.0, 0, W_ / 2], [0, 420.0, H_ / 2], [0, 0, 1]])
    rng = np.random.default_rng(6)
    if kind == "depth":
        gy, gx = np.mgrid[0:H_, 0:W_].astype(np.float32)
        ts = np.arange(T_, dtype=np.float32)[:, None, None]
        depth = (2 + np.sin(gx / 40 + ts / 5) + 0.3 * np.cos(gy / 30)).astype(np.float32)
        f = from_depth(_frames(rng, T_, H_, W_), depth, K_)
    else:
        f = _track_field(rng, T_, H_, W_, K_)
    save_field(f, tmp_path / "field.npz")
    size = (tmp_path / "field.npz").stat().st_size
    assert size <= 60e6, size / 1e6
    assert_round_trip(f, load_field(tmp_path / "field.npz"), every=7)
