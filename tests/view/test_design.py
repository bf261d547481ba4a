"""Keyframes → trajectory, and the saved path read back in every format gsdit writes."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from gsdit.camera.formats import ImportContext, read_cameras
from gsdit.camera.moves import move_pose
from gsdit.errors import InputError
from gsdit.view.design import PathDesign, pose_state

K = np.array([[50.0, 0.0, 28.0], [0.0, 50.0, 20.0], [0.0, 0.0, 1.0]])


def _pose(seed, shift=(0.0, 0.0, 0.0)):
    M = np.eye(4)
    M[:3, :3] = Rotation.from_rotvec(np.random.default_rng(seed).normal(0, 0.2, 3)).as_matrix()
    M[:3, 3] = shift
    return M


def test_pose_state_gives_the_pose_back():
    for seed in range(20):
        M = np.eye(4)
        M[:3, :3] = Rotation.random(random_state=seed).as_matrix()
        M[:3, 3] = np.random.default_rng(seed).normal(size=3)
        np.testing.assert_allclose(move_pose(pose_state(M), 1.0, 1.0), M, atol=1e-12)


@pytest.mark.parametrize("interp", ["linear", "spline", "slerp"])
def test_path_passes_through_every_keyframe(interp):
    d = PathDesign(20, K)
    keys = {0: _pose(0), 8: _pose(1, (0.2, 0, 0)), 19: _pose(2, (0.3, -0.1, 0.2))}
    for f, M in keys.items():
        d.add(f, M)
    d.set_interpolation(interp)
    traj = d.trajectory("p")
    assert len(traj) == 20 and traj.mode == "relative" and traj.K is None and traj.time is None
    for f, M in keys.items():
        np.testing.assert_allclose(traj.c2w[f], M, atol=1e-9)


def test_angles_unwrap_the_short_way():
    d = PathDesign(3, K)
    a, b = np.eye(4), np.eye(4)
    a[:3, :3] = Rotation.from_euler("y", 170, degrees=True).as_matrix()
    b[:3, :3] = Rotation.from_euler("y", -170, degrees=True).as_matrix()
    d.add(0, a)
    d.add(2, b)
    d.set_interpolation("linear")
    mid = d.trajectory().c2w[1, :3, :3]
    np.testing.assert_allclose(mid, Rotation.from_euler("y", 180, degrees=True).as_matrix(), atol=1e-9)


def test_focal_and_time_of_keyframes():
    d = PathDesign(9, K)
    d.add(0, np.eye(4))
    d.add(8, np.eye(4), K=np.diag([100.0, 100.0, 1.0]))
    traj = d.trajectory()
    np.testing.assert_allclose(traj.K[[0, 8], 1, 1], [50.0, 100.0])
    np.testing.assert_allclose(traj.K[:, :2, 2], np.tile(K[:2, 2], (9, 1)))  # principal point kept
    d.set_time(1, 4.0)  # 8 output frames over 4 source frames: half speed
    np.testing.assert_allclose(d.trajectory().time, np.arange(9) / 2)
    d.set_time(1, 0.0)  # the same time at both keys: a freeze
    np.testing.assert_allclose(d.trajectory().time, np.zeros(9))


def test_one_keyframe_per_frame_and_bad_input():
    d = PathDesign(5, K)
    d.add(2, np.eye(4))
    d.add(2, _pose(3))  # moves the key of frame 2
    assert len(d) == 1
    np.testing.assert_allclose(d.keyframes[0].c2w, _pose(3))
    for bad in (
        lambda: d.add(5, np.eye(4)),
        lambda: d.set_time(0, 9.0),
        lambda: d.set_interpolation("cubic"),
    ):
        with pytest.raises(InputError):
            bad()
    d.delete(0)
    with pytest.raises(InputError, match="no keyframe"):
        d.trajectory()


def test_posed_design_is_global():
    d = PathDesign(4, K, posed=True)
    d.add(0, np.eye(4))
    assert d.trajectory().mode == "global"


@pytest.mark.parametrize("fmt", ["gsdit", "nerfstudio", "camera-path", "realestate10k"])
def test_saved_path_reads_back(fmt, tmp_path, rendered, start_app):
    import shutil

    from gsdit.pipeline.options import ClipOptions
    from gsdit.view.sources import load_view_source

    out = tmp_path / "out"
    shutil.copytree(rendered, out)
    src = load_view_source(ClipOptions(video=out))
    app = start_app(src)
    app.add_keyframe(np.eye(4))
    app.set_time(src.num_frames - 1)
    app.add_keyframe(_pose(4, (0.1, 0.0, 0.05)), K=src.K * np.array([[1.2], [1.2], [1.0]]))
    path = app.save_path("trip", fmt)
    assert path.parent == out and path.name.startswith("trip.")
    assert app.gui_status.value == f"saved {path.name}"
    ctx = ImportContext(src.num_frames, src.width, src.height, src.K)
    (back,) = read_cameras(path, fmt, ctx)
    want = app.design.trajectory("trip")
    np.testing.assert_allclose(back.c2w, want.c2w, atol=1e-4)
    np.testing.assert_allclose(back.intrinsics(src.K), want.intrinsics(src.K), rtol=1e-4)
    import json

    assert path.name in json.loads((out / "summary.json").read_text())["files"]
