"""Pseudo 4D Gaussian fields: builders, edits, file round-trips."""

import numpy as np
import pytest

from gsdit.errors import InputError
from gsdit.field import (
    PseudoGaussianField,
    RigidEdit,
    apply_rigid_edit,
    export_ply,
    from_depth,
    from_reference_frame,
    from_tracks,
    load_field,
    read_ply,
    save_field,
)
from gsdit.field.ply import SH_C0
from gsdit.tracking import Tracks

H, W, T = 12, 16, 3
K = np.array([[20.0, 0, W / 2], [0, 22.0, H / 2], [0, 0, 1]])


def _frames(rng):
    return rng.integers(0, 256, size=(T, H, W, 3), dtype=np.uint8)


def _project(P, K):
    return np.stack(
        [K[0, 0] * P[..., 0] / P[..., 2] + K[0, 2], K[1, 1] * P[..., 1] / P[..., 2] + K[1, 2]], -1
    )


def test_from_depth_projects_back_to_pixel_centres():
    rng = np.random.default_rng(0)
    depth = rng.uniform(1, 3, size=(T, H, W)).astype(np.float32)
    depth[1, 2, 3] = 0.0  # no measurement
    depth[2, 0, 0] = np.nan
    f = from_depth(_frames(rng), depth, K)
    assert f.positions.shape == (T, H * W, 3) and f.colors.shape == (T, H * W, 3)
    assert f.source == "depth"
    assert not f.alive[1, 2 * W + 3] and not f.alive[2, 0] and f.alive.sum() == T * H * W - 2
    uv = _project(f.positions[0].astype(np.float64), K).reshape(H, W, 2)
    ii, jj = np.mgrid[0:H, 0:W]
    np.testing.assert_allclose(uv[..., 0], jj + 0.5, atol=1e-4)
    np.testing.assert_allclose(uv[..., 1], ii + 0.5, atol=1e-4)
    np.testing.assert_allclose(f.positions[0, :, 2], depth[0].reshape(-1), rtol=1e-6)
    # scale: 0.6 px footprint at the pixel's median depth
    z_med = np.median(depth[:, 5, 5])
    assert f.scales[5 * W + 5] == pytest.approx(0.6 * z_med / 21.0, rel=1e-5)
    g = f.frame(1)
    assert g.means.shape[0] == H * W - 1


def test_from_tracks_with_identity_tracks_matches_depth_lifting_at_query_frame():
    rng = np.random.default_rng(1)
    frames = _frames(rng)
    d = rng.uniform(1, 2, size=(H, W)).astype(np.float32)
    ii, jj = np.mgrid[0:H, 0:W]
    xy = np.broadcast_to(np.stack([jj + 0.5, ii + 0.5], -1), (T, H, W, 2)).astype(np.float32)
    visible = np.ones((T, H, W), bool)
    visible[2, :4] = False
    tr = Tracks(xy=xy, depth=np.broadcast_to(d, (T, H, W)), visible=visible, query_frame=1, K=K)
    f = from_tracks(tr, frames)
    ref = from_depth(frames, np.broadcast_to(d, (T, H, W)), K)
    np.testing.assert_allclose(f.positions[1], ref.positions[1], atol=1e-6)
    np.testing.assert_allclose(f.colors, frames[1].reshape(-1, 3) / 255.0, atol=1e-6)
    assert f.alive.all()  # occluded points are kept by default
    f2 = from_tracks(tr, frames, keep_occluded=False)
    assert f2.alive[2].sum() == H * W - 4 * W


def test_from_reference_frame_is_a_static_world():
    rng = np.random.default_rng(2)
    frames = _frames(rng)
    depth = rng.uniform(1, 2, size=(T, H, W)).astype(np.float32)
    c2w = np.stack([np.eye(4)] * T)
    c2w[1, :3, 3] = [0.1, 0.0, 0.0]  # camera 1 moved right: the points move left in its view
    c2w[2, :3, :3] = np.array([[0, 0, 1], [0, 1, 0], [-1, 0, 0]], float)  # rotated 90° about y
    f = from_reference_frame(frames, depth, K, c2w, reference=0)
    world = [np.c_[f.positions[t], np.ones(H * W)] @ c2w[t].T for t in range(T)]
    for t in range(1, T):
        np.testing.assert_allclose(world[t][:, :3], world[0][:, :3], atol=1e-5)
    np.testing.assert_allclose(f.positions[1, :, 0], f.positions[0, :, 0] - 0.1, atol=1e-6)


def test_rigid_edit_rotates_about_centroid_and_ramps():
    rng = np.random.default_rng(3)
    frames = _frames(rng)
    depth = np.full((T, H, W), 2.0, np.float32)
    f = from_depth(frames, depth, K)
    mask = np.zeros((H, W), bool)
    mask[3:7, 4:9] = True
    edit = RigidEdit(rotation_deg=90.0, axis=(0.0, 0.0, 1.0), translation=(0.2, 0.0, 0.0))
    g = apply_rigid_edit(f, mask, edit)
    sel = mask.reshape(-1)
    # frame 0: ramp 0, untouched; frame 2: full motion; frame 1: half
    np.testing.assert_array_equal(g.positions[0], f.positions[0])
    np.testing.assert_array_equal(g.positions[2][~sel], f.positions[2][~sel])
    for t, frac in [(1, 0.5), (2, 1.0)]:
        p0, p1 = f.positions[t][sel].astype(np.float64), g.positions[t][sel].astype(np.float64)
        np.testing.assert_allclose(p1.mean(0), p0.mean(0) + frac * np.array([0.2, 0, 0]), atol=1e-5)
        a = np.deg2rad(90 * frac)
        R = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
        np.testing.assert_allclose(p1 - p1.mean(0), (p0 - p0.mean(0)) @ R.T, atol=1e-5)
    with pytest.raises(InputError, match="edit mask"):
        apply_rigid_edit(f, np.zeros((5, 5), bool), edit)
    with pytest.raises(InputError, match="ramp"):
        apply_rigid_edit(f, mask, RigidEdit(rotation_deg=10, start=2, end=1))


def test_field_npz_round_trip(tmp_path):
    rng = np.random.default_rng(4)
    f = from_depth(_frames(rng), rng.uniform(1, 2, size=(T, H, W)).astype(np.float32), K)
    save_field(f, tmp_path / "field.npz", compact=False)  # the DESIGN.md layout, exact
    g = load_field(tmp_path / "field.npz")
    for name in ("positions", "colors", "scales", "opacities", "K", "alive"):
        np.testing.assert_array_equal(getattr(g, name), getattr(f, name))
    assert g.image_size == (H, W) and g.source == "depth"
    with np.load(tmp_path / "field.npz") as z:
        assert z["positions"].dtype == np.float32 and tuple(z["image_size"]) == (H, W)
    np.savez(tmp_path / "bad.npz", positions=np.zeros((1, 2, 3)))
    with pytest.raises(InputError, match="missing"):
        load_field(tmp_path / "bad.npz")
    with pytest.raises(InputError, match="not found"):
        load_field(tmp_path / "nope.npz")


def test_ply_export_uses_3dgs_attributes(tmp_path):
    rng = np.random.default_rng(5)
    frames = _frames(rng)
    f = from_depth(frames, rng.uniform(1, 2, size=(T, H, W)).astype(np.float32), K, opacity=0.8)
    n = export_ply(f, tmp_path / "t0.ply", t=0)
    assert n == H * W
    header = (tmp_path / "t0.ply").read_bytes().split(b"end_header")[0].decode()
    for name in [
        "x",
        "y",
        "z",
        "f_dc_0",
        "f_dc_1",
        "f_dc_2",
        "opacity",
        "scale_0",
        "scale_2",
        "rot_0",
        "rot_3",
    ]:
        assert f"property float {name}\n" in header
    cols = read_ply(tmp_path / "t0.ply")
    np.testing.assert_allclose(cols["x"], f.positions[0, :, 0], atol=1e-6)
    np.testing.assert_allclose(0.5 + SH_C0 * cols["f_dc_0"], frames[0, ..., 0].reshape(-1) / 255, atol=1e-5)
    np.testing.assert_allclose(1 / (1 + np.exp(-cols["opacity"])), 0.8, atol=1e-5)
    np.testing.assert_allclose(np.exp(cols["scale_1"]), f.scales, rtol=1e-5)
    np.testing.assert_allclose(cols["rot_0"], 1.0)


# ----------------------------------------------------------------------------------------------------
# reference / footprint attributes, footprints(), fractional times
# ----------------------------------------------------------------------------------------------------
def _track_field(T=3, N=5, **kw):
    rng = np.random.default_rng(7)
    args = dict(
        positions=rng.uniform(-1, 1, (T, N, 3)) + [0, 0, 3],
        colors=rng.uniform(0, 1, (N, 3)),
        scales=np.full(N, 0.01),
        opacities=np.ones(N),
        K=K,
        image_size=(H, W),
        source="tracks",
    )
    args.update(kw)
    return PseudoGaussianField(**args)


@pytest.mark.parametrize(
    "change,needle",
    [
        (dict(reference=np.zeros(4, np.int32)), "reference must be"),
        (dict(reference=np.zeros(5, np.float32)), "reference must be"),
        (dict(reference=np.array([0, 1, 2, 3, 0])), "reference frames must lie"),
        (dict(reference=np.array([0, -1, 0, 0, 0])), "reference frames must lie"),
        (dict(footprint=np.ones(4)), "footprint must be"),
        (dict(footprint=np.array([1, 1, np.nan, 1, 1.0])), "footprint hold non-finite"),
        (dict(footprint=np.array([1, 1, 0.0, 1, 1])), "footprint must be > 0"),
        (dict(footprint=np.array([1, 1, -1.0, 1, 1])), "footprint must be > 0"),
    ],
)
def test_reference_and_footprint_are_validated(change, needle):
    with pytest.raises(InputError, match=needle) as info:
        _track_field(**change)
    assert "\n" not in str(info.value)


def test_reference_and_footprint_are_kept_and_round_trip(tmp_path):
    f = _track_field(reference=np.array([0, 2, 2, 1, 0], np.int64), footprint=np.full(5, 0.02))
    assert f.reference.dtype == np.int32 and f.references == [0, 1, 2]
    for compact in (False, True):
        save_field(f, tmp_path / "f.npz", compact=compact)
        g = load_field(tmp_path / "f.npz")
        np.testing.assert_array_equal(g.reference, f.reference)
        np.testing.assert_allclose(g.footprint, f.footprint, rtol=1e-6)
    assert _track_field().references == []


def test_footprints_of_each_kind_of_field():
    f = _track_field(footprint=np.arange(1, 6) * 0.01)
    np.testing.assert_allclose(f.footprints(f.positions[0]), np.arange(1, 6) * 0.01, rtol=1e-6)
    legacy = _track_field(scales=np.full(5, 0.03))  # written before footprints were stored
    np.testing.assert_allclose(legacy.footprints(legacy.positions[0]), 0.03 / 0.6, rtol=1e-6)
    rng = np.random.default_rng(8)
    depth = rng.uniform(1, 3, (T, H, W)).astype(np.float32)
    d = from_depth(_frames(rng), depth, K)
    np.testing.assert_allclose(d.frame(1).footprint, depth[1].reshape(-1) / 21.0, rtol=1e-6)  # z / f


def test_track_field_interpolates_exactly_between_frames():
    f = _track_field(T=3)
    for t0, a in [(0, 0.5), (1, 0.5), (0, 0.25), (1, 0.9)]:
        g = f.frame(t0, time=t0 + a)
        want = (1 - a) * f.positions[t0].astype(np.float64) + a * f.positions[t0 + 1]
        np.testing.assert_allclose(g.means, want, atol=1e-6)
        np.testing.assert_array_equal(g.colors, f.colors)
    np.testing.assert_array_equal(f.frame(0, time=2.0).means, f.positions[2])  # whole times: that frame


def test_track_field_owner_change_is_drawn_by_the_nearer_frame():
    alive = np.ones((2, 5), bool)
    alive[1, 0] = False  # Gaussian 0 ends after frame 0 (its owner changes)
    alive[0, 1] = False  # Gaussian 1 starts at frame 1 (the new owner)
    f = _track_field(T=2, alive=alive)
    early, late = f.frame(0, time=0.25), f.frame(0, time=0.75)
    assert len(early.means) == len(late.means) == 4  # one of the two at every time, never none or both
    np.testing.assert_allclose(early.means[0], f.positions[0, 0], atol=1e-6)  # at its own frame's place
    np.testing.assert_allclose(late.means[0], f.positions[1, 1], atol=1e-6)
    np.testing.assert_allclose(
        early.means[1:], 0.75 * f.positions[0, 2:] + 0.25 * f.positions[1, 2:], atol=1e-6
    )


def test_depth_field_slow_motion_moves_on_every_output_frame():
    from gsdit.camera import Trajectory
    from gsdit.field import render_field

    n, h, w = 4, 8, 16
    ii, jj = np.mgrid[0:h, 0:w]
    frames = np.stack([0.5 + 0.4 * np.sin((jj - 1.5 * t) / 1.7 + ii / 3.0) for t in range(n)])  # moves
    frames = np.repeat(frames[..., None], 3, -1).astype(np.float32)
    Kd = np.array([[20.0, 0, w / 2], [0, 20.0, h / 2], [0, 0, 1]])
    f = from_depth(frames, np.full((n, h, w), 2.0, np.float32), Kd)
    times = np.arange(2 * n - 1) / 2.0  # half speed
    out = render_field(f, Trajectory(np.broadcast_to(np.eye(4), (len(times), 4, 4)), time=times))
    diffs = [np.abs(out.rgb[i + 1] - out.rgb[i]).max() for i in range(len(times) - 1)]
    assert min(diffs) > 0.02, diffs  # no held frames
    np.testing.assert_allclose(out.rgb[1], 0.5 * (out.rgb[0] + out.rgb[2]), atol=0.02)  # a blend at t=0.5


def test_depth_field_blends_agreeing_depths_and_keeps_edges_on_a_surface():
    frames = np.zeros((2, 1, 4, 3), np.float32)
    frames[1] = 1.0
    depth = np.array([[[2.0, 1.0, 2.0, 0.0]], [[2.08, 3.0, 0.0, 2.0]]], np.float32)
    # pixel 0: same surface (4 % apart) → blended; pixel 1: a depth edge (1 → 3) → nearer frame's point;
    # pixel 2: alive at frame 0 only; pixel 3: alive at frame 1 only
    Kd = np.array([[4.0, 0, 2], [0, 4.0, 0.5], [0, 0, 1]])
    f = from_depth(frames, depth, Kd)
    for a in (0.25, 0.5, 0.75):
        g = f.frame(0, time=a)
        z = g.means[:, 2]
        assert len(z) == 4
        assert z[0] == pytest.approx((1 - a) * 2.0 + a * 2.08, rel=1e-6)
        assert z[1] == pytest.approx(1.0 if a < 0.5 else 3.0)  # never a point floating at ~2 m
        assert z[2] == pytest.approx(2.0) and z[3] == pytest.approx(2.0)
        np.testing.assert_allclose(g.colors[0], a, atol=1e-6)
        np.testing.assert_allclose(g.colors[1], 0.0 if a < 0.5 else 1.0)
        np.testing.assert_allclose(g.colors[2], 0.0)
        np.testing.assert_allclose(g.colors[3], 1.0)
    with pytest.raises(InputError, match="frame 5"):
        f.frame(5)
