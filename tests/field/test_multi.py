"""Multi-reference fields (gsdit.field.multi): the ownership rule on hand-made references, a posed static
world fused from two references, ground-truth track references, the greedy choice and the grammar."""

from __future__ import annotations

import numpy as np
import pytest
from posed_scene import posed_scene

from gsdit.errors import InputError
from gsdit.field import PseudoGaussianField, from_depth, from_reference_frame, from_tracks
from gsdit.field.multi import (
    ReferenceField,
    choose_references,
    fuse_references,
    landing_coverage,
    parse_references,
    pixel_of,
    reference_mask,
    seen_by_poses,
    seen_by_tracks,
    source_coverage,
)

K1 = np.array([[10.0, 0, 2.0], [0, 10.0, 0.5], [0, 0, 1]])  # a 1x4-pixel image


def _ref(r: int, T: int, seen: np.ndarray, alive: np.ndarray | None = None, H: int = 1, W: int = 4):
    """A single-reference track field of frame r: the pixels of an HxW image at z = 1 at every time."""
    N = H * W
    ii, jj = np.divmod(np.arange(N), W)
    K = np.array([[10.0, 0, W / 2], [0, 10.0, H / 2], [0, 0, 1]])
    p = np.stack([(jj + 0.5 - K[0, 2]) / 10.0, (ii + 0.5 - K[1, 2]) / 10.0, np.ones(N)], -1)
    f = PseudoGaussianField(
        positions=np.broadcast_to(p, (T, N, 3)),
        colors=np.full((N, 3), r / max(T - 1, 1)),
        scales=np.full(N, 0.05),
        opacities=np.ones(N),
        K=K,
        image_size=(H, W),
        source="tracks",
        alive=alive,
        reference=np.full(N, r),
        footprint=np.full(N, 0.1),
    )
    return ReferenceField(f, np.asarray(seen, bool))


def _expected_alive(t: int, i: int, refs: list[int], seen: list[np.ndarray], alive: list[np.ndarray]):
    """The rule of the module docstring written out: a reference j comes before i at time t when it is
    strictly nearer, or as near and earlier; i's Gaussian is drawn when no such j's frame sees it."""
    out = alive[i][t].copy()
    for j, r in enumerate(refs):
        before = abs(t - r) < abs(t - refs[i]) or (abs(t - r) == abs(t - refs[i]) and r < refs[i])
        if j != i and before:
            out &= ~seen[i][r]
    return out


# ----------------------------------------------------------------------------------------------------
# Ownership
# ----------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_fused_alive_follows_the_ownership_rule(seed):
    rng = np.random.default_rng(seed)
    T, refs = 6, [0, 2, 5]
    seen = [rng.random((T, 4)) < 0.6 for _ in refs]
    alive = [rng.random((T, 4)) < 0.85 for _ in refs]
    parts = [_ref(r, T, s, a) for r, s, a in zip(refs, seen, alive, strict=True)]
    fused = fuse_references(parts, rule="visibility")
    assert fused.num_gaussians == 12 and fused.references == refs
    np.testing.assert_array_equal(fused.reference, np.repeat(refs, 4))
    for t in range(T):
        want = np.concatenate([_expected_alive(t, i, refs, seen, alive) for i in range(3)])
        np.testing.assert_array_equal(fused.alive[t], want, err_msg=f"t={t}")


def test_a_surface_seen_by_every_reference_is_drawn_once_by_the_nearest():
    T, refs = 5, [0, 2, 4]
    parts = [_ref(r, T, np.ones((T, 4), bool)) for r in refs]  # a static surface every frame sees
    fused = fuse_references(parts, rule="visibility")
    a = fused.alive.reshape(T, 3, 4)
    np.testing.assert_array_equal(a.sum(axis=1), 1)  # exactly one reference per pixel at every t
    for t in range(T):
        nearest = min(range(3), key=lambda i: (abs(t - refs[i]), refs[i]))  # ties: the earlier frame
        assert a[t, nearest].all(), t
    assert a[1, 0].all() and a[3, 1].all()  # t=1 ties 0 and 2 → 0; t=3 ties 2 and 4 → 2


def test_what_the_nearer_references_do_not_see_stays_alive_from_a_farther_one():
    T, refs = 5, [0, 2, 4]
    seen = [np.ones((T, 4), bool) for _ in refs]
    seen[2][[0, 2], 3] = False  # frames 0 and 2 do not see pixel 3 of reference 4 (e.g. occluded there)
    fused = fuse_references([_ref(r, T, s) for r, s in zip(refs, seen, strict=True)], rule="visibility")
    a = fused.alive.reshape(T, 3, 4)
    assert a[:, 2, 3].all()  # reference 4 draws it at every time
    assert not a[:2, 2, :3].any()  # the rest of reference 4 only where it is the nearest
    assert a[4, 2].all()


def test_a_single_reference_is_returned_as_it_is():
    part = _ref(3, 5, np.ones((5, 4), bool))
    assert fuse_references([part]) is part.field


def test_fuse_references_refuses_bad_parts():
    T = 4
    ok = _ref(0, T, np.ones((T, 4), bool))
    with pytest.raises(InputError, match="at least one"):
        fuse_references([])
    with pytest.raises(InputError, match="repeat"):
        fuse_references([ok, _ref(0, T, np.ones((T, 4), bool))])
    with pytest.raises(InputError, match="share frames"):
        fuse_references([ok, _ref(2, T + 1, np.ones((T + 1, 4), bool))])
    with pytest.raises(InputError, match="share frames"):
        fuse_references([ok, _ref(2, T, np.ones((T, 6), bool), W=6)])
    with pytest.raises(InputError, match="seen must be"):
        fuse_references([ok, _ref(2, T, np.ones((T, 3), bool))])
    rng = np.random.default_rng(0)
    depth_field = from_depth(rng.random((T, 1, 4, 3)), np.ones((T, 1, 4)), K1)
    with pytest.raises(InputError, match="single-reference track fields"):
        fuse_references([ok, ReferenceField(depth_field, np.ones((T, 4), bool))])
    no_foot = ok.field.with_(footprint=None)
    with pytest.raises(InputError, match="single-reference track fields"):
        fuse_references([ReferenceField(no_foot, ok.seen)])


# ----------------------------------------------------------------------------------------------------
# A static posed world: two references carried by the poses
# ----------------------------------------------------------------------------------------------------
def _coverage(field: PseudoGaussianField) -> np.ndarray:  # [T, H, W] bool at each source camera
    from gsdit.camera import Trajectory
    from gsdit.field import render_field

    T = field.num_frames
    eye = np.broadcast_to(np.eye(4), (T, 4, 4)).copy()
    return render_field(field, Trajectory(eye, None, np.arange(T, dtype=float))).alpha >= 0.5


def _double_drawn(field: PseudoGaussianField, t: int, spot: float = 0.75) -> int:
    """Pixels of camera t where alive Gaussians of two different references land on the same spot (within
    ``spot`` px of each other) at the same depth (5 %): one surface drawn twice."""
    H, W = field.image_size
    alive = np.ones(field.num_gaussians, bool) if field.alive is None else field.alive[t]
    p, ref = field.positions[t][alive].astype(np.float64), field.reference[alive]
    u = field.K[0, 0] * p[:, 0] / p[:, 2] + field.K[0, 2]
    v = field.K[1, 1] * p[:, 1] / p[:, 2] + field.K[1, 2]
    ok = (u >= 0) & (u < W) & (v >= 0) & (v < H)
    u, v, z, ref = u[ok], v[ok], p[ok, 2], ref[ok]
    pix = v.astype(int) * W + u.astype(int)
    count = 0
    for q in np.unique(pix):
        here = np.flatnonzero(pix == q)
        if len(np.unique(ref[here])) < 2:
            continue
        a, b = here[:, None], here[None]
        same = (ref[a] != ref[b]) & (np.abs(z[a] - z[b]) <= 0.05 * np.minimum(z[a], z[b]))
        same &= (u[a] - u[b]) ** 2 + (v[a] - v[b]) ** 2 <= spot**2
        count += bool(same.any())
    return count


def test_posed_scene_fused_covers_the_union_and_draws_each_surface_once():
    s = posed_scene()
    parts = []
    for r in (0, 2):
        f = from_reference_frame(s.frames, s.depth, s.K, s.c2w, reference=r)
        parts.append(ReferenceField(f, seen_by_poses(f, s.depth)))
    # the reference frame sees all its own pixels; the other end sees less (the box hides some plane)
    assert parts[0].seen[0].all() and 0.5 < parts[0].seen[2].mean() < 0.95
    fused = fuse_references(parts)
    assert fused.references == [0, 2]
    singles = [_coverage(p.field) for p in parts]
    union, cov = singles[0] | singles[1], _coverage(fused)
    T, H, W = cov.shape
    for t in range(T):
        # what a reference draws there, fused draws — but for pixels whose owner lands near the pixel's
        # edge (the surface rule drops the other reference's Gaussian of that pixel)
        assert (union[t] & ~cov[t]).mean() <= 0.03, t
        assert cov[t].mean() >= union[t].mean() - 0.03
    assert cov[1].mean() > max(singles[0][1].mean(), singles[1][1].mean())  # the middle camera gains
    naive = fused.with_(alive=np.concatenate([p.field.alive for p in parts], axis=1))  # no ownership
    for t in range(T):
        doubled, naive_doubled = _double_drawn(fused, t), _double_drawn(naive, t)
        assert naive_doubled > 0.5 * H * W  # without the rule most surface is drawn twice
        assert doubled <= 0.025 * H * W, (t, doubled)  # with it: at most a column along the box edge


def test_seen_by_poses_needs_the_point_in_front_of_the_frame_depth():
    s = posed_scene()
    f = from_reference_frame(s.frames, s.depth, s.K, s.c2w, reference=0)
    seen = seen_by_poses(f, s.depth)
    far = s.depth.copy()
    far[1] *= 1.3  # frame 1's depth disagrees everywhere: it sees nothing of reference 0
    assert seen[1].any() and not seen_by_poses(f, far)[1].any()
    holes = s.depth.copy()
    holes[1] = 0.0  # no measurement: nothing seen
    assert not seen_by_poses(f, holes)[1].any()


# ----------------------------------------------------------------------------------------------------
# Tracks
# ----------------------------------------------------------------------------------------------------
def test_seen_by_tracks_with_and_without_depth_maps():
    T, H, W = 2, 1, 4
    xy = np.zeros((T, H, W, 2), np.float32)
    xy[..., 0] = [0.5, 1.5, 2.5, 3.5]
    xy[..., 1] = 0.5
    xy[1, 0, 3, 0] = 4.5  # frame 1: track 3 left the image
    depth = np.full((T, H, W), 2.0, np.float32)
    depth[1, 0, 2] = 0.0  # frame 1: track 2 has no depth
    visible = np.ones((T, H, W), bool)
    visible[1, 0, 0] = False  # frame 1: track 0 occluded
    seen = seen_by_tracks(visible, xy, depth)
    np.testing.assert_array_equal(seen, [[1, 1, 1, 1], [0, 1, 0, 0]])
    maps = np.full((T, H, W), 2.05, np.float32)  # within 5 %
    maps[0, 0, 1] = 1.0  # frame 0's pixel 1 is an occluder in front of track 1: tracked visible, not seen
    seen = seen_by_tracks(visible, xy, depth, maps)
    np.testing.assert_array_equal(seen, [[1, 0, 1, 1], [0, 1, 0, 0]])


def test_ground_truth_tracks_two_references_cover_the_last_frame_better():
    from gsdit.synth.dataset import sequence_scene
    from gsdit.synth.groundtruth import dense_tracks
    from gsdit.synth.raycast import render_scene

    T = 8
    scene, _ = sequence_scene(1, T, 48, 48)
    src = render_scene(scene)
    K = src.K[0]

    def build(r: int) -> ReferenceField:
        tr = dense_tracks(scene, r)
        f = from_tracks(tr, src.rgb, K=K)
        return ReferenceField(f, seen_by_tracks(tr.visible, tr.xy, tr.depth, src.depth))

    single = build(0)
    fused = fuse_references([single, build(T - 1)])
    c1, c2 = source_coverage(single.field, [T - 1])[0], source_coverage(fused, [T - 1])[0]
    assert c1 < 0.95 and c2 > c1 + 0.05 and c2 > 0.97
    assert source_coverage(fused, [0])[0] >= source_coverage(single.field, [0])[0] - 1e-9


# ----------------------------------------------------------------------------------------------------
# Choosing references
# ----------------------------------------------------------------------------------------------------
def _window_builder(T: int, reach: int, calls: list[int], H: int = 4, W: int = 8):
    """Reference r exists (and is seen) only within ``reach`` frames of r: frame k is covered iff some
    chosen reference lies within ``reach`` of k."""

    def build(r: int) -> ReferenceField:
        calls.append(r)
        k = np.arange(T)
        alive = np.broadcast_to((np.abs(k - r) <= reach)[:, None], (T, H * W)).copy()
        return _ref(r, T, alive, alive, H=H, W=W)

    return build


def test_choose_references_stops_at_the_coverage_target():
    calls, steps = [], []
    fused, refs, history = choose_references(
        _window_builder(6, 1, calls), 6, on_step=lambda r, c: steps.append((list(r), c.copy()))
    )
    assert refs == [0, 2, 4] and calls == refs  # frame 0, then the first uncovered frame each time
    assert len(history) == 3 and [s[0] for s in steps] == [[0], [0, 2], [0, 2, 4]]
    np.testing.assert_array_equal(history[0], [1, 1, 0, 0, 0, 0])
    assert history[-1].min() >= 0.98 and fused.references == refs
    np.testing.assert_allclose(landing_coverage(fused), history[-1])


def test_choose_references_respects_max_refs_and_never_repeats():
    calls = []
    _, refs, history = choose_references(_window_builder(9, 0, calls), 9, max_refs=3)
    assert len(refs) == 3 and len(set(refs)) == 3 and refs[0] == 0 and len(history) == 3
    calls = []
    _, refs, _ = choose_references(_window_builder(3, 0, calls), 3, coverage=1.01)  # never reached
    assert sorted(refs) == [0, 1, 2] and sorted(calls) == [0, 1, 2]


def test_landing_coverage_counts_pixels_and_their_neighbours():
    T, H, W = 2, 4, 8
    alive = np.zeros((T, H * W), bool)
    alive[0, 2 * W + 3] = True  # one Gaussian: its pixel and 4 neighbours
    cov = landing_coverage(_ref(0, T, alive, alive, H=H, W=W).field)
    np.testing.assert_allclose(cov, [5 / (H * W), 0.0])


def test_pixel_of_and_reference_mask():
    T, H, W = 3, 2, 4
    parts = [_ref(r, T, np.ones((T, H * W), bool), H=H, W=W) for r in (0, 2)]
    fused = fuse_references(parts)
    rc = pixel_of(fused)
    np.testing.assert_array_equal(rc[: H * W], rc[H * W :])
    np.testing.assert_array_equal(rc[W + 2], [1, 2])
    mask = np.zeros((T, H, W), bool)
    mask[0, 0, 1] = True  # frame 0 only: reference 0's Gaussian (0, 1)
    mask[2, 1, 3] = True  # frame 2 only: reference 2's Gaussian (1, 3)
    sel = reference_mask(fused, mask)
    assert np.flatnonzero(sel).tolist() == [1, H * W + W + 3]
    assert reference_mask(fused, mask[0]).sum() == 2  # an [H, W] mask selects that pixel in both


# ----------------------------------------------------------------------------------------------------
# --references grammar
# ----------------------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "spec,T,want",
    [
        ("auto", 9, "auto"),
        (" AUTO ", 9, "auto"),
        (None, 9, None),
        ("1", 9, [0]),
        ("2", 9, [0, 8]),
        ("3", 9, [0, 4, 8]),
        ("4", 7, [0, 2, 4, 6]),
        ("9", 9, list(range(9))),
        (3, 5, [0, 2, 4]),
        ("0,2", 9, [0, 2]),
        ("5,1,5,3", 9, [5, 1, 3]),  # duplicates dropped, order kept
        ("4,", 9, [4]),
        ([2, 0], 3, [2, 0]),
    ],
)
def test_parse_references_grammar(spec, T, want):
    assert parse_references(spec, T) == want


def test_parse_references_evenly_spaced_always_has_first_and_last():
    for T in range(2, 30):
        for n in range(2, T + 1):
            got = parse_references(str(n), T)
            assert got[0] == 0 and got[-1] == T - 1 and len(got) == n and got == sorted(set(got))


@pytest.mark.parametrize(
    "spec,T,needle",
    [
        ("0", 9, "at least 1"),
        ("-2", 9, "at least 1"),
        ("10", 9, "exceeds"),
        ("0,99", 9, "frame 99 outside"),
        ("-1,2", 9, "frame -1 outside"),
        ("x", 9, "auto, N or frames"),
        ("1,x", 9, "auto, N or frames"),
        ("2.5", 9, "auto, N or frames"),
        (",", 9, "no frame"),
        ([], 9, "no frame"),
    ],
)
def test_parse_references_refusals(spec, T, needle):
    with pytest.raises(InputError, match=needle) as info:
        parse_references(spec, T)
    assert "--references" in str(info.value) and "\n" not in str(info.value)
