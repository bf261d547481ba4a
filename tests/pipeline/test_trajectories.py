"""The cameras of a command: presets, files, --trajectory-from (gsdit.pipeline.trajectories)."""

import numpy as np
import pytest
from paths import DATA

from gsdit.camera import K_from_fov, make_trajectory, save_trajectory
from gsdit.errors import InputError
from gsdit.pipeline.options import CameraOptions
from gsdit.pipeline.trajectories import Shot, focus_depth, recording_cameras, trajectories_for

W, H, T = 64, 48, 9
SHOT = Shot(num_frames=T, K=K_from_fov(W, H, 60.0), width=W, height=H, subject_depth=3.0)


def test_focus_depth_of_an_orbit_is_its_pivot():
    traj = make_trajectory("orbit:left:40", 20, None, W, H)
    assert focus_depth(traj.c2w) == pytest.approx(2.0, abs=1e-9)


def test_focus_depth_of_a_straight_dolly_is_unknown():
    c2w = np.repeat(np.eye(4)[None], 10, 0)
    c2w[:, 2, 3] = np.linspace(0, 1, 10)
    assert focus_depth(c2w) is None


def test_a_gsdit_file_reads_like_its_preset(tmp_path):
    preset = make_trajectory("arcball:up", T, SHOT.K, W, H)
    save_trajectory(preset, tmp_path / "a.json")
    (got,) = trajectories_for(CameraOptions(trajectory=[str(tmp_path / "a.json")]), SHOT)
    np.testing.assert_allclose(got.c2w, preset.c2w, atol=1e-12)
    assert got.mode == "relative"


def test_a_longer_file_is_resampled_to_the_clip(tmp_path):
    save_trajectory(make_trajectory("orbit:left:30", 33, SHOT.K, W, H), tmp_path / "o.json")
    (got,) = trajectories_for(CameraOptions(trajectory=[str(tmp_path / "o.json")]), SHOT)
    assert len(got) == T
    want = make_trajectory("orbit:left:30", T, SHOT.K, W, H)
    np.testing.assert_allclose(got.c2w, want.c2w, atol=1e-9)  # the same path at the clip's frames


def test_trajectory_from_a_file_is_anchored_and_scaled(tmp_path):
    # A recording orbiting a point 5 m ahead, in a world of its own (first camera not at the origin).
    orbit = make_trajectory("orbit:right:30", T, SHOT.K, W, H).c2w.copy()
    orbit[:, :3, 3] *= 2.5  # pivot (0, 0, 2) -> (0, 0, 5)
    world = np.eye(4)
    world[:3, 3] = (4.0, -1.0, 7.0)
    save_trajectory(
        type(make_trajectory("static", 1, None, W, H))(world @ orbit, mode="global"), tmp_path / "r.json"
    )
    traj = recording_cameras(tmp_path / "r.json", SHOT, CameraOptions())
    np.testing.assert_allclose(traj.c2w[0], np.eye(4), atol=1e-9)
    assert focus_depth(traj.c2w) == pytest.approx(SHOT.subject_depth, rel=1e-6)  # 5 m scaled to d0 = 3 m
    unscaled = recording_cameras(tmp_path / "r.json", SHOT, CameraOptions(align_scale=False))
    assert focus_depth(unscaled.c2w) == pytest.approx(5.0, rel=1e-6)


@pytest.mark.skipif(not (DATA / "rgbd-7scenes").is_dir(), reason="real RGB-D data not found")
def test_trajectory_from_an_rgbd_recording():
    traj = recording_cameras(DATA / "rgbd-7scenes", SHOT, CameraOptions())
    assert len(traj) == T and traj.mode == "relative"
    np.testing.assert_allclose(traj.c2w[0], np.eye(4), atol=1e-9)
    assert np.abs(traj.c2w[-1, :3, 3]).max() > 0  # the recording moves


def test_trajectory_from_needs_depth_to_scale(tmp_path):
    save_trajectory(make_trajectory("orbit:left:20", T, None, W, H), tmp_path / "o.json")
    no_depth = Shot(T, SHOT.K, W, H)
    with pytest.raises(InputError, match="--no-align-scale"):
        recording_cameras(tmp_path / "o.json", no_depth, CameraOptions())


def test_no_camera_at_all():
    with pytest.raises(InputError, match="--trajectory"):
        trajectories_for(CameraOptions(), SHOT)
