"""Synthetic scenes: determinism, exact geometry (z-depth on analytic surfaces), ids, textures that move
with their objects, full coverage of ±30° arcball novel views, serialisation."""

from __future__ import annotations

import json
import time

import numpy as np
import pytest

from gsdit.errors import InputError
from gsdit.io.clip import Clip
from gsdit.synth import (
    Scene,
    SceneObject,
    make_scene,
    raycast,
    raycast_pixels,
    render_scene,
    rotvec_to_matrix,
    scene_clip,
)

H, W = 64, 96  # small frames keep the tests fast


def _small(seed: int = 0, **kw) -> Scene:
    return make_scene(seed, height=H, width=W, **kw)


def _unproject(depth, K, c2w):  # [H,W], [3,3], [4,4] -> world points [H,W,3]
    h, w = depth.shape
    j, i = np.meshgrid(np.arange(w) + 0.5, np.arange(h) + 0.5)
    pix = np.stack([j, i, np.ones_like(j)], -1)
    Xc = (pix @ np.linalg.inv(K).T) * depth[..., None].astype(np.float64)
    return Xc @ c2w[:3, :3].T + c2w[:3, 3]


def _to_local(scene, m, t, X):  # world points [N,3] -> object m's local frame at time t
    P = scene.objects[m].pose(t)
    return (X - P[:3, 3]) @ P[:3, :3]


def _reference_cast(scene, c2w, K, t, h, w):
    """Independent NumPy twin: unit-length rays, ray length per object, nearest wins, then z = s·(d·ẑ)."""
    j, i = np.meshgrid(np.arange(w) + 0.5, np.arange(h) + 0.5)
    dc = np.stack([j, i, np.ones_like(j)], -1) @ np.linalg.inv(K).T
    dc /= np.linalg.norm(dc, axis=-1, keepdims=True)
    d = dc @ c2w[:3, :3].T
    o = c2w[:3, 3]
    best = np.full((h, w), np.inf)
    ids = np.full((h, w), -1)
    for m, obj in enumerate(scene.objects):
        P = obj.pose(t)
        R, p = P[:3, :3], P[:3, 3]
        ol = R.T @ (o - p)
        dl = d @ R  # rows: Rᵀ d
        with np.errstate(divide="ignore", invalid="ignore"):
            if obj.kind == "sphere":
                b = dl @ ol
                disc = b**2 - (ol @ ol - obj.radius**2)
                s = -b - np.sqrt(disc)
            elif obj.kind == "plane":
                s = -ol[2] / dl[..., 2]
                hit = ol[:2] + s[..., None] * dl[..., :2]
                s = np.where(np.all(np.abs(hit) <= np.asarray(obj.half_extents[:2]), -1), s, np.nan)
            else:
                h3 = np.asarray(obj.half_extents)
                t1, t2 = (-h3 - ol) / dl, (h3 - ol) / dl
                tn = np.minimum(t1, t2).max(-1)
                tf = np.maximum(t1, t2).min(-1)
                s = np.where(tn <= tf, tf if obj.inward else tn, np.nan)
        s = np.where(np.isfinite(s) & (s > 1e-6), s, np.inf)
        closer = s < best
        best = np.where(closer, s, best)
        ids = np.where(closer, m, ids)
    z = best * dc[..., 2]
    return np.where(ids >= 0, z, 0.0), ids


# ---------------------------------------------------------------------------------------------------------


def test_determinism_and_seeds_differ():
    a, b, c = _small(3), _small(3), _small(4)
    assert a.to_dict() == b.to_dict()
    assert a.to_dict() != c.to_dict()
    ra = render_scene(a, times=[0, 7], return_local=True)
    rb = render_scene(b, times=[0, 7], return_local=True)
    rc = render_scene(c, times=[0, 7])
    for name in ("rgb", "depth", "ids", "local"):
        np.testing.assert_array_equal(getattr(ra, name), getattr(rb, name))
    assert np.mean(ra.rgb != rc.rgb) > 0.5
    # Every foreground object is in view (not hidden) in the first frame.
    assert set(np.unique(ra.ids[0])) == set(range(len(a.objects)))


def test_scene_layout():
    s = make_scene(1)
    assert [o.name for o in s.objects[:2]] == ["ground", "backdrop"]
    assert s.objects[0].kind == "plane" and s.objects[1].kind == "box" and s.objects[1].inward
    fg = s.objects[2:]
    assert len(fg) == 5 and {o.kind for o in fg} == {"sphere", "box"}
    assert any(not o.is_static for o in fg)
    np.testing.assert_allclose(s.K, [[443.405, 0, 256], [0, 443.405, 160], [0, 0, 1]], atol=1e-3)
    # Every foreground object starts 1.5–3 m in front of the camera; the first sits near the pivot.
    w2c = np.linalg.inv(s.camera_c2w(0.0))
    Xc = np.array([w2c[:3, :3] @ o.position_at(0.0) + w2c[:3, 3] for o in fg])
    assert np.all((Xc[:, 2] > 1.45) & (Xc[:, 2] < 3.05)), Xc
    assert np.linalg.norm(Xc[0] - [0, 0, 2]) < 0.5
    # No overlap (bounding spheres), above the ground (y < 0 is above), clear of the camera, at all times.
    for t in np.linspace(0, s.num_frames - 1, 25):
        eye = s.camera_c2w(t)[:3, 3]
        for a, oa in enumerate(fg):
            ca = oa.position_at(t)
            assert ca[1] + oa.extent_along([0, 1, 0], t) < 0
            assert np.linalg.norm(ca - eye) > oa.bounding_radius + 0.3
            for ob in fg[a + 1 :]:
                assert np.linalg.norm(ca - ob.position_at(t)) > oa.bounding_radius + ob.bounding_radius


def test_depth_is_z_on_analytic_surfaces_and_matches_reference():
    s = _small(0)
    t = 17.0
    r = render_scene(s, times=[t], return_local=True)
    depth, ids, local = r.depth[0], r.ids[0], r.local[0]
    c2w = s.camera_c2w(t)
    assert np.all(ids >= 0) and np.all(depth > 0)
    assert set(np.unique(ids)) >= {0, 1, 2}
    X = _unproject(depth, s.K, c2w)
    for m in np.unique(ids):
        sel = ids == m
        obj = s.objects[m]
        xl = _to_local(s, m, t, X[sel])
        if obj.kind == "sphere":
            np.testing.assert_allclose(np.linalg.norm(xl, axis=1), obj.radius, atol=1e-4)
        elif obj.kind == "plane":
            np.testing.assert_allclose(xl[:, 2], 0.0, atol=1e-4)
        else:
            gap = np.max(np.abs(xl) - np.asarray(obj.half_extents), axis=1)  # 0 on the box surface
            np.testing.assert_allclose(gap, 0.0, atol=1e-4)
        np.testing.assert_allclose(local[sel], xl, atol=2e-4)
    # The independent NumPy caster (ray lengths converted to z) agrees.
    z_ref, ids_ref = _reference_cast(s, c2w, s.K, t, H, W)
    assert np.mean(ids_ref == ids) > 0.999
    same = ids_ref == ids
    np.testing.assert_allclose(depth[same], z_ref[same], rtol=1e-6, atol=1e-5)
    # z is not the ray length: corner pixels have a longer ray than z.
    ray_len = np.linalg.norm(X - c2w[:3, 3], axis=-1)
    assert ray_len[0, 0] > depth[0, 0] * 1.05


def test_ids_consistent_with_depth():
    s = _small(2)
    times = [0, 30]
    full = render_scene(s, times=times)
    bg_scene = Scene.from_dict({**s.to_dict(), "objects": s.to_dict()["objects"][:2]})
    bg = render_scene(bg_scene, times=times)
    fg = full.ids >= 2
    assert fg.mean() > 0.05
    # Object pixels lie in front of the ground/backdrop behind them; background pixels are untouched.
    assert np.all(full.depth[fg] < bg.depth[fg])
    np.testing.assert_array_equal(full.depth[~fg], bg.depth[~fg])
    np.testing.assert_array_equal(full.ids[~fg], bg.ids[~fg])
    np.testing.assert_array_equal(full.rgb[~fg], bg.rgb[~fg])


def test_textures_move_with_objects():
    s = _small(5)
    t0, t1 = 0.0, 30.0
    m = 2  # the first foreground object always moves
    assert not s.objects[m].is_static
    r0 = raycast(s, s.camera_c2w(t0), s.K, t0)
    sel = r0.ids == m
    assert sel.sum() > 50
    loc0 = r0.local[sel].astype(np.float64)
    # Local point -> world at t1 by the object's pose -> camera t1 -> pixel.
    Xw = s.local_to_world(np.full(len(loc0), m), loc0, t1)
    assert np.median(np.linalg.norm(Xw - s.local_to_world(np.full(len(loc0), m), loc0, t0), axis=1)) > 0.02
    c2w1 = s.camera_c2w(t1)
    Xc = (Xw - c2w1[:3, 3]) @ c2w1[:3, :3]
    uvw = Xc @ s.K.T
    uv = uvw[:, :2] / uvw[:, 2:]
    inside = (uv[:, 0] > 0) & (uv[:, 0] < W) & (uv[:, 1] > 0) & (uv[:, 1] < H) & (Xc[:, 2] > 0)
    # Exact rays through the projections: visible (depth test) <=> the same object and local point.
    zh, idh, lh = raycast_pixels(s, c2w1, s.K, t1, uv[inside])
    visible = np.abs(zh - Xc[inside, 2]) < 1e-5
    assert visible.mean() > 0.6
    assert np.all(idh[visible] == m)
    np.testing.assert_allclose(lh[visible], loc0[inside][visible], atol=2e-4)  # float32 local at t0
    agree = (idh == m) & (np.linalg.norm(lh - loc0[inside], axis=1) < 1e-3)
    np.testing.assert_array_equal(agree, visible)
    # Nearest-pixel lookup in the rendered frame t1 agrees within about a pixel footprint.
    r1 = raycast(s, c2w1, s.K, t1)
    ij = np.floor(uv[inside][visible]).astype(int)
    ids1 = r1.ids[ij[:, 1], ij[:, 0]]
    err = np.linalg.norm(r1.local[ij[:, 1], ij[:, 0]] - loc0[inside][visible], axis=1)
    foot = Xc[inside, 2][visible] / s.K[0, 0]
    near = err < 3 * foot / 0.3
    assert np.mean(ids1 == m) > 0.8  # misses are silhouette pixels (the object is ~120 px here)
    assert np.mean(near[ids1 == m]) > 0.95


def _arcball_offset(direction, deg: float) -> np.ndarray:  # [4,4] in source-camera coordinates
    """DESIGN.md arcball: c2w(θ) = T(p)·R(θ)·T(−p) about the pivot p = (0,0,2), R about d × ẑ."""
    p = np.array([0.0, 0.0, 2.0])
    d = np.array([direction[0], direction[1], 0.0])
    R = rotvec_to_matrix(np.cross(d, [0.0, 0.0, 1.0]) * np.deg2rad(deg))
    out = np.eye(4)
    out[:3, :3] = R
    out[:3, 3] = p - R @ p
    assert np.allclose(R @ [0, 0, 1], (p - out[:3, 3]) / np.linalg.norm(p - out[:3, 3]))  # looks at p
    return out


@pytest.mark.parametrize("seed", [0, 7])
def test_novel_views_full_coverage(seed):
    s = _small(seed)
    dirs = [(np.cos(a), np.sin(a)) for a in np.deg2rad(np.arange(0, 360, 45))]
    cams, times = [], []
    for t in (0.0, 24.0, 48.0):
        for d in dirs:
            for deg in (15.0, 30.0):
                cams.append(s.camera_c2w(t) @ _arcball_offset(d, deg))
                times.append(t)
    r = render_scene(s, c2w=np.stack(cams), times=np.array(times))
    assert np.all(r.ids >= 0)
    assert np.all(r.depth > 0.1)  # no camera inside or touching an object
    assert np.all(np.isfinite(r.depth))
    # The identity offset reproduces the source view exactly.
    src = render_scene(s, c2w=s.camera_c2w(24.0) @ _arcball_offset((1.0, 0.0), 0.0), times=[24.0])
    np.testing.assert_array_equal(src.rgb, render_scene(s, times=[24.0]).rgb)


def test_roundtrip_json_and_clip():
    s = _small(11, num_frames=9)
    d = json.loads(json.dumps(s.to_dict()))
    s2 = Scene.from_dict(d)
    assert s2.to_dict() == s.to_dict()
    r, r2 = render_scene(s), render_scene(s2)
    np.testing.assert_array_equal(r.rgb, r2.rgb)
    np.testing.assert_array_equal(r.depth, r2.depth)
    clip = scene_clip(s, r)
    assert isinstance(clip, Clip)
    assert clip.frames.shape == (9, H, W, 3) and clip.masks.dtype == np.int32
    np.testing.assert_allclose(clip.c2w, s.camera_path())
    np.testing.assert_allclose(clip.K, s.K)
    assert clip.fps == s.fps
    with pytest.raises(InputError, match="format"):
        Scene.from_dict({"format": "something-else"})


def test_bad_input():
    s = _small(0, num_frames=4)
    with pytest.raises(InputError, match="times"):
        render_scene(s, c2w=s.camera_path(), times=[0.0, 1.0])
    with pytest.raises(InputError, match="K must be"):
        render_scene(s, K=np.eye(3)[:2])
    with pytest.raises(InputError, match="kind"):
        SceneObject(kind="cone")
    with pytest.raises(InputError, match="num_frames"):
        make_scene(0, num_frames=0)


def test_render_resized_and_timing():
    """Not asserted: prints the wall time of the default 49 × 320 × 512 render (compile separately)."""
    s = make_scene(0)
    t = time.perf_counter()
    render_scene(s, times=[0.0], height=8, width=8)  # compile (or load the on-disk cache)
    t_compile = time.perf_counter() - t
    t = time.perf_counter()
    r = render_scene(s)
    t_render = time.perf_counter() - t
    print(f"\nsynth: compile/cache-load {t_compile:.2f} s, 49x320x512 render {t_render:.2f} s")
    assert r.rgb.shape == (49, 320, 512, 3) and np.all(r.ids >= 0)
    # A half-size render with the default rescaled K sees the same scene.
    half = render_scene(s, times=[0.0], height=160, width=256)
    np.testing.assert_allclose(half.K[0], np.diag([0.5, 0.5, 1.0]) @ s.K)
    assert np.mean(half.ids[0] == r.ids[0, 1::2, 1::2]) > 0.97
