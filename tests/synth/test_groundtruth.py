"""Ground truth of synthetic scenes (exact re-finding, occlusion, out of frame) and of RGB-D video, and the
cross-check between the two on a static scene."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from paths import DATA

from gsdit.errors import InputError
from gsdit.eval import compute_tapvid3d_metrics, compute_tapvid_metrics
from gsdit.eval.rgbd_gt import rgbd_tracks
from gsdit.synth import CameraPath, Scene, SceneObject, make_scene, raycast_pixels, render_scene
from gsdit.synth.groundtruth import dense_tracks, pixel_centres, tapvid_arrays, track_points
from gsdit.tracking import load_tracks, save_tracks

T, H, W = 8, 48, 64


@pytest.fixture(scope="module")
def scene() -> Scene:
    return make_scene(3, num_frames=T, height=H, width=W)


def _corridor(T_: int = 9) -> Scene:
    """Static camera at the origin looking down +z at a wall (z = 5); a sphere crosses the view at z = 2."""
    return Scene(
        objects=[
            SceneObject(kind="plane", name="wall", half_extents=(50.0, 50.0, 0.0), position=(0.0, 0.0, 5.0)),
            SceneObject(
                kind="sphere",
                name="ball",
                radius=0.3,
                position=(-0.6, 0.0, 2.0),
                velocity=(3.6 / (T_ - 1), 0.0, 0.0),
            ),
        ],
        K=np.array([[50.0, 0.0, W / 2], [0.0, 50.0, H / 2], [0.0, 0.0, 1.0]]),
        width=W,
        height=H,
        num_frames=T_,
        fps=8.0,
        camera=CameraPath(start=(0, 0, 0), end=(0, 0, 0), duration=T_ - 1, target=(0, 0, 2)),
    )


def test_visible_points_are_refound_exactly(scene):
    q = 3
    pt = track_points(scene, q, pixel_centres(H, W))
    assert pt.visible[q].all()  # every query pixel hits a surface inside the room
    np.testing.assert_allclose(pt.xy[q], pixel_centres(H, W), atol=1e-9)
    K = pt.K[0]
    for t in range(T):
        idx = np.flatnonzero(pt.visible[t])
        assert idx.size > 0.5 * H * W
        z, ids, local = raycast_pixels(scene, scene.camera_c2w(t), K, float(t), pt.xy[t, idx])
        # the ray through the projected position hits the very same surface point
        np.testing.assert_array_equal(ids, pt.ids[idx])
        np.testing.assert_allclose(local, pt.local[idx], atol=1e-8)
        np.testing.assert_allclose(z, pt.depth[t, idx], rtol=1e-10)
        # conversely, an in-frame point marked occluded is not what the ray through its projection hits
        hidden = np.flatnonzero(pt.in_frame[t] & ~pt.visible[t])
        if hidden.size:
            _, ids_h, local_h = raycast_pixels(scene, scene.camera_c2w(t), K, float(t), pt.xy[t, hidden])
            refound = (ids_h == pt.ids[hidden]) & np.all(np.abs(local_h - pt.local[hidden]) < 1e-6, axis=-1)
            assert not refound.any()
        # and the camera-frame point agrees with depth and position
        X = pt.xyz[t, idx]
        np.testing.assert_allclose(X[:, 0] / X[:, 2] * K[0, 0] + K[0, 2], pt.xy[t, idx, 0], atol=1e-8)


def test_occluded_behind_another_object_and_out_of_frame():
    sc = _corridor()
    # query frame 0: the wall at the image centre (the ball is still to the left) and the ball's centre
    f = sc.K[0, 0]
    ball_u = W / 2 + f * (-0.6) / 2.0
    pt = track_points(sc, 0, np.array([[W / 2, H / 2], [ball_u, H / 2]]))
    wall, ball = 0, 1
    assert pt.ids.tolist() == [0, 1]
    np.testing.assert_allclose(pt.depth[:, wall], 5.0)  # static camera, static wall
    np.testing.assert_allclose(pt.xy[:, wall], [[W / 2, H / 2]] * sc.num_frames, atol=1e-9)
    # the ball's centre x(t) = −0.6 + 0.45 t: it blocks the centre ray (the z axis) while |x(t)| < 0.3
    t_cover = [t for t in range(sc.num_frames) if abs(-0.6 + 0.45 * t) < 0.29]
    assert t_cover, "the ball must pass the centre ray"
    assert pt.visible[0, wall] and pt.visible[-1, wall]
    assert not pt.visible[t_cover, wall].any()
    assert pt.in_frame[:, wall].all()
    # the ball leaves the frame to the right: out of frame, position beyond W
    gone = pt.xy[:, ball, 0] >= W
    assert gone[-1]
    assert not pt.visible[gone, ball].any() and not pt.in_frame[gone, ball].any()
    assert pt.visible[0, ball]


def test_back_of_a_sphere_is_occluded_by_its_front():
    sc = _corridor()
    # a ball point seen at t = 0, then rotated to the far side by spinning the ball half a turn
    sc.objects[1] = replace(
        sc.objects[1],
        velocity=(0.0, 0.0, 0.0),
        position=(0.0, 0.0, 2.0),
        angular_velocity=(0.0, np.pi / (sc.num_frames - 1), 0.0),
    )
    pt = track_points(sc, 0, np.array([[W / 2, H / 2]]))
    assert pt.ids[0] == 1 and pt.visible[0, 0]
    np.testing.assert_allclose(pt.depth[-1, 0], 2.3, atol=1e-9)  # the back pole
    assert pt.in_frame[-1, 0] and not pt.visible[-1, 0]


def test_dense_tracks_file_and_tapvid_arrays_give_perfect_metrics(scene, tmp_path):
    tr = dense_tracks(scene, 2)
    assert tr.shape == (T, H, W) and tr.query_frame == 2
    save_tracks(tr, tmp_path / "tracks.npz")
    back = load_tracks(tmp_path / "tracks.npz")
    np.testing.assert_array_equal(back.xy, tr.xy)
    np.testing.assert_array_equal(back.visible, tr.visible)
    rng = np.random.default_rng(0)
    pix = np.stack([rng.integers(0, H, 300), rng.integers(0, W, 300)], -1)
    a = tapvid_arrays(tr, pix)
    # raster coordinates of the 256x256 evaluation frames: (x − 0.5)·256/W
    np.testing.assert_allclose(a["query_points"][:, 2], (pix[:, 1] + 0.5 - 0.5) * 256 / W)
    m = compute_tapvid_metrics(
        a["query_points"][None],
        a["occluded"][None],
        a["target_points"][None],
        a["occluded"][None],
        a["target_points"][None],
        "first",
    )
    assert m["average_jaccard"][0] == 1.0 and m["occlusion_accuracy"][0] == 1.0
    assert m["average_pts_within_thresh"][0] == 1.0
    K = tr.K
    m3 = compute_tapvid3d_metrics(
        a["occluded"], a["tracks_xyz"], a["occluded"], a["tracks_xyz"], [K[0, 0], K[1, 1], K[0, 2], K[1, 2]]
    )
    assert m3["average_jaccard"][0] == pytest.approx(1.0)
    # a shifted prediction is not perfect
    m_bad = compute_tapvid_metrics(
        a["query_points"][None],
        a["occluded"][None],
        a["target_points"][None],
        a["occluded"][None],
        a["target_points"][None] + 3.0,
        "first",
    )
    assert m_bad["average_jaccard"][0] < 0.7


def _static(sc: Scene) -> Scene:
    objs = [
        replace(o, velocity=(0.0, 0.0, 0.0), angular_velocity=(0.0, 0.0, 0.0), osc_amplitude=(0.0, 0.0, 0.0))
        for o in sc.objects
    ]
    return replace(sc, objects=objs)


def test_static_scene_agrees_with_the_rgbd_depth_pose_formula():
    # 96x128: at coarser sizes the nearest-pixel depth lookup of the RGB-D rule misses on slanted surfaces
    h, w = 96, 128
    sc = _static(make_scene(5, num_frames=T, height=h, width=w))
    r = render_scene(sc)
    q = 4
    syn = dense_tracks(sc, q)
    rgbd = rgbd_tracks(r.depth, r.K[0], r.c2w, query_frame=q)
    assert rgbd.query_valid.all() and rgbd.evaluable.all()
    np.testing.assert_allclose(rgbd.tracks.xy, syn.xy, atol=2e-3)  # float32 depth maps: ~1e-7 relative
    np.testing.assert_allclose(rgbd.tracks.depth, syn.depth, rtol=1e-5)
    # visibility: the depth test against rendered depth maps agrees except next to depth edges, and it
    # almost never calls an occluded point visible
    a, b = rgbd.tracks.visible, syn.visible
    assert (a == b).mean() > 0.985
    assert (a & ~b).mean() < 0.003
    assert a[q].all() and 0.02 < (~b).mean() < 0.5  # the scene does have occlusions and exits


def test_rgbd_tolerance_rule_and_missing_depth():
    depth = np.full((3, 8, 10), 2.0, np.float32)
    c2w = np.repeat(np.eye(4)[None], 3, 0)
    K = np.array([[10.0, 0, 5.0], [0, 10.0, 4.0], [0, 0, 1]])
    depth[1, 2, 3] = 2.0 + 0.02 + 0.02 * 2.0 - 1e-4  # just within 2 cm + 2 %
    depth[1, 2, 4] = 2.0 + 0.02 + 0.02 * 2.0 + 1e-3  # just outside: occluded (something else measured)
    depth[1, 2, 5] = 0.0  # no measurement at the target: occluded and not evaluable
    depth[0, 5, 5] = 0.0  # no query depth: no track
    gt = rgbd_tracks(depth, K, c2w, query_frame=0)
    v, e = gt.tracks.visible, gt.evaluable
    assert v[1, 2, 3] and not v[1, 2, 4] and not v[1, 2, 5]
    assert e[1, 2, 4] and not e[1, 2, 5]
    assert not gt.query_valid[5, 5] and not v[:, 5, 5].any() and not e[:, 5, 5].any()
    with pytest.raises(InputError, match="query_frame"):
        rgbd_tracks(depth, K, c2w, query_frame=3)


def test_real_rgbd_ground_truth():
    folder = DATA / "rgbd-7scenes"
    if not folder.is_dir():
        pytest.skip(f"real RGB-D data not found at {folder}")
    from gsdit.io.rgbd import load_rgbd_folder

    clip = load_rgbd_folder(folder, max_frames=6)
    gt = rgbd_tracks(clip.depth, clip.K, clip.c2w, query_frame=0)
    valid = gt.query_valid
    assert 0.8 < valid.mean() < 0.99  # ~11 % of the pixels have no depth
    # consecutive Kinect frames: most pixels with depth stay visible under the 2 cm + 2 % rule
    assert gt.tracks.visible[1][valid].mean() > 0.9
    # the track of the query frame is the pixel grid
    ys, xs = np.nonzero(valid)
    np.testing.assert_allclose(gt.tracks.xy[0, ys, xs], np.stack([xs + 0.5, ys + 0.5], -1), atol=1e-3)
