"""TrajectoryCrafter and ViewCrafter traj.txt: gsdit's relative cameras against transcriptions of each tool's
own pose code (written here from their formulas, independently of gsdit's module)."""

from __future__ import annotations

import copy

import numpy as np
import pytest
from scipy.interpolate import UnivariateSpline, interp1d

from gsdit.camera.formats import ImportContext, detect_format, read_cameras
from gsdit.camera.trajectory import validate_trajectory
from gsdit.errors import InputError

K = np.array([[500.0, 0.0, 512.0], [0.0, 500.0, 288.0], [0.0, 0.0, 1.0]])
DEPTH = 2.5  # the subject depth at the centre pixel (metres)


# --- the tools' code, transcribed -----------------------------------------------------------------------


def their_interp(values, n):  # txt_interpolation + the pinned ends of generate_traj_txt
    x = np.linspace(0, 1, len(values))
    if len(values) > 3:
        y = UnivariateSpline(x, values, k=3)(np.linspace(0, 1, n))
        y[0], y[-1] = values[0], values[-1]
        return y
    return interp1d(x, values)(np.linspace(0, 1, n))


def rx(deg):
    a = np.deg2rad(deg)
    return np.array([[1, 0, 0, 0], [0, np.cos(a), -np.sin(a), 0], [0, np.sin(a), np.cos(a), 0], [0, 0, 0, 1]])


def ry(deg):
    a = np.deg2rad(deg)
    return np.array([[np.cos(a), 0, np.sin(a), 0], [0, 1, 0, 0], [-np.sin(a), 0, np.cos(a), 0], [0, 0, 0, 1]])


def tc_sphere2pose(c2w, theta, phi, r):  # TrajectoryCrafter models/utils.py
    c = copy.deepcopy(c2w)
    c[2, 3] -= r
    return ry(phi) @ (rx(theta) @ c)


def tc_poses(lines, n, depth, radius_scale=1.0):  # demo.py get_poses, camera == 'traj'
    radius = depth * radius_scale
    c2w_init = np.diag([-1.0, 1.0, -1.0, 1.0])
    theta, phi = lines[0], lines[1]
    r = [v * radius for v in lines[2]]
    thetas, phis, rs = their_interp(theta, n), their_interp(phi, n), their_interp(r, n)
    poses = np.stack(
        [tc_sphere2pose(c2w_init, th, ph, rr) for th, ph, rr in zip(thetas, phis, rs, strict=True)]
    )
    poses[:, 2, 3] += radius
    return poses[0], poses  # pose_s (anchor_idx 0), pose_t


def tc_warp(points, pose_s, pose_t):  # Warper.compute_transformed_points: points in camera-1 coordinates
    T = pose_t @ np.linalg.inv(pose_s)
    return points @ T[:3, :3].T + T[:3, 3]


def vc_poses(lines, n, depth, elevation=5.0, center_scale=1.0):  # viewcrafter.py + utils/pvd_utils.py
    radius = depth * center_scale
    e = np.deg2rad(180 - elevation)
    pose_obj = np.eye(4)
    pose_obj[:3, :3] = [[1, 0, 0], [0, np.cos(e), np.sin(e)], [0, -np.sin(e), np.cos(e)]]
    pose_obj[:3, 3] = [0, 0, radius]
    anchor = np.linalg.inv(pose_obj) @ np.eye(4)  # world_point_to_obj after world_point_to_kth
    phi, theta, r = lines
    phis, thetas, rs = their_interp(phi, n), their_interp(theta, n), their_interp(r, n)
    rs = rs * anchor[2, 3]
    cams = []
    for th, ph, rr in zip(thetas, phis, rs, strict=True):
        c = copy.deepcopy(anchor)
        c[2, 3] += rr
        cams.append(ry(ph) @ (rx(th) @ c))
    return anchor, np.stack(cams)  # OpenCV c2w in their object frame


def project(K, X):  # [N,3] camera points -> [N,2] pixels
    x = X @ K.T
    return x[:, :2] / x[:, 2:3]


def write_traj(path, lines):
    path.write_text("\n".join(" ".join(repr(float(v)) for v in line) for line in lines) + "\n")


def cubic(a, b, c, d, k=7):  # samples of a cubic in u at k points: the smoothing spline reproduces it
    u = np.linspace(0, 1, k)
    return list(a + b * u + c * u**2 + d * u**3)


def cubic_at(a, b, c, d, n):
    u = np.linspace(0, 1, n)
    return a + b * u + c * u**2 + d * u**3


@pytest.fixture
def points():
    rng = np.random.default_rng(0)
    return np.column_stack([rng.uniform(-1, 1, 50), rng.uniform(-0.6, 0.6, 50), rng.uniform(1.5, 6, 50)])


# --- TrajectoryCrafter ----------------------------------------------------------------------------------


def test_trajectorycrafter_matches_their_warper(tmp_path, points):
    lines = [
        [0, 2, 10, 15, 12, 6, 0, -2, -5],
        [0, -3, -10, -20, -30, -25, -17],
        [0, 0.02, 0.09, 0.16, 0.25, 0.2],
    ]
    write_traj(tmp_path / "traj.txt", lines)
    (traj,) = read_cameras(tmp_path / "traj.txt", "trajectorycrafter", ImportContext(subject_depth=DEPTH))
    assert traj.mode == "relative" and len(traj) == 49 and traj.K is None
    validate_trajectory(traj, num_frames=49)
    pose_s, pose_t = tc_poses(lines, 49, DEPTH)
    for t in range(49):
        ours = (points - traj.c2w[t, :3, 3]) @ traj.c2w[t, :3, :3]  # inv(c2w) · X
        np.testing.assert_allclose(ours, tc_warp(points, pose_s, pose_t[t]), atol=1e-9)
        np.testing.assert_allclose(
            project(K, ours), project(K, tc_warp(points, pose_s, pose_t[t])), atol=1e-6
        )


def test_trajectorycrafter_known_path_and_pivot(tmp_path):
    """Cubic θ(u), φ(u) with r = 0: the camera orbits the point (0, 0, radius), which stays at the centre."""
    th, ph = (0, 30, -20, 8), (0, -10, 40, -15)
    write_traj(tmp_path / "traj.txt", [cubic(*th), cubic(*ph), [0, 0]])
    (traj,) = read_cameras(
        tmp_path / "traj.txt", "trajectorycrafter", ImportContext(num_frames=24, subject_depth=DEPTH)
    )
    assert len(traj) == 24
    expected = [
        np.linalg.inv(tc_sphere2pose(np.eye(4), a, b, 0.0))
        for a, b in zip(cubic_at(*th, 24), cubic_at(*ph, 24), strict=True)
    ]
    pivot = np.array([[0.0, 0.0, DEPTH]])
    for t in range(24):
        # the camera in the source frame: T_z(R)·Rx(−θ)·Ry(−φ)·T_z(−R), written out here
        Tz = np.eye(4)
        Tz[2, 3] = DEPTH
        np.testing.assert_allclose(traj.c2w[t], Tz @ expected[t] @ np.linalg.inv(Tz), atol=1e-9)
        X = (pivot - traj.c2w[t, :3, 3]) @ traj.c2w[t, :3, :3]
        np.testing.assert_allclose(project(K, X), [[512.0, 288.0]], atol=1e-6)
    # + θ moves the camera up (−y), + φ to the right (+x) at the middle frame
    mid = traj.c2w[12, :3, 3]
    assert cubic_at(*th, 24)[12] > 0 and mid[1] < 0
    assert cubic_at(*ph, 24)[12] > 0 and mid[0] > 0


def test_trajectorycrafter_r_moves_forward(tmp_path):
    write_traj(tmp_path / "traj.txt", [[0, 0], [0, 0], [0, 0.4]])
    (traj,) = read_cameras(tmp_path / "traj.txt", "trajectorycrafter", ImportContext(subject_depth=2.0))
    np.testing.assert_allclose(traj.c2w[-1, :3, 3], [0, 0, 0.8], atol=1e-12)
    np.testing.assert_allclose(traj.c2w[0], np.eye(4), atol=1e-12)


def test_trajectorycrafter_needs_subject_depth(tmp_path):
    write_traj(tmp_path / "traj.txt", [[0, 5], [0, 5], [0, 0]])
    with pytest.raises(InputError, match="needs the clip's depth"):
        read_cameras(tmp_path / "traj.txt", "trajectorycrafter")


# --- ViewCrafter ----------------------------------------------------------------------------------------


def test_viewcrafter_matches_their_renderer(tmp_path, points):
    lines = [[0, -3, -15, -20, -15, -3, 0], [0, -2, -5, -10, -8, -5, 0, 2, 5], [0, -0.2]]
    write_traj(tmp_path / "traj.txt", lines)
    (traj,) = read_cameras(tmp_path / "traj.txt", "viewcrafter", ImportContext(subject_depth=DEPTH))
    assert traj.mode == "relative" and len(traj) == 25
    anchor, cams = vc_poses(lines, 25, DEPTH)
    world = points @ anchor[:3, :3].T + anchor[:3, 3]  # the source camera's points in their object frame
    for t in range(25):
        theirs = (world - cams[t, :3, 3]) @ cams[t, :3, :3]
        ours = (points - traj.c2w[t, :3, 3]) @ traj.c2w[t, :3, :3]
        np.testing.assert_allclose(ours, theirs, atol=1e-9)
        np.testing.assert_allclose(project(K, ours), project(K, theirs), atol=1e-6)


def test_viewcrafter_known_path_and_pivot(tmp_path):
    ph, th = (0, 40, -30, 10), (0, -25, 10, 5)
    write_traj(tmp_path / "traj.txt", [cubic(*ph), cubic(*th), [0, 0]])
    (traj,) = read_cameras(
        tmp_path / "traj.txt", "viewcrafter", ImportContext(num_frames=30, subject_depth=DEPTH)
    )
    anchor, cams = vc_poses([cubic_at(*ph, 30), cubic_at(*th, 30), [0, 0]], 30, DEPTH)
    for t in range(30):
        np.testing.assert_allclose(traj.c2w[t], np.linalg.inv(anchor) @ cams[t], atol=1e-9)
        X = (np.array([[0.0, 0.0, DEPTH]]) - traj.c2w[t, :3, 3]) @ traj.c2w[t, :3, :3]
        np.testing.assert_allclose(project(K, X), [[512.0, 288.0]], atol=1e-6)
    assert traj.c2w[15, 0, 3] > 0  # + d_φ: right
    lines = [[0, 0], [0, -20], [0, 0]]
    write_traj(tmp_path / "up.txt", lines)
    (up,) = read_cameras(tmp_path / "up.txt", "viewcrafter", ImportContext(subject_depth=DEPTH))
    assert up.c2w[-1, 1, 3] < 0  # − d_θ: up
    write_traj(tmp_path / "fwd.txt", [[0, 0], [0, 0], [0, -0.3]])
    (fwd,) = read_cameras(tmp_path / "fwd.txt", "viewcrafter", ImportContext(subject_depth=DEPTH))
    assert fwd.c2w[-1, 2, 3] > 0  # − d_r: forward


def test_the_two_are_not_interchangeable(tmp_path):
    write_traj(tmp_path / "traj.txt", [[0, 10], [0, 20], [0, 0.2]])
    ctx = ImportContext(subject_depth=DEPTH)
    (a,) = read_cameras(tmp_path / "traj.txt", "trajectorycrafter", ctx)
    (b,) = read_cameras(tmp_path / "traj.txt", "viewcrafter", ctx)
    assert np.abs(a.c2w[-1] - b.c2w[-1]).max() > 0.1


def test_detection_asks_which(tmp_path):
    write_traj(tmp_path / "traj.txt", [[0, 10], [0, 20], [0, 0.2]])
    with pytest.raises(InputError, match="trajectorycrafter, viewcrafter; pass --from") as e:
        detect_format(tmp_path / "traj.txt")
    assert "\n" not in str(e.value)
    (tmp_path / "four.txt").write_text("0 1\n0 1\n0 1\n0 1\n")
    with pytest.raises(InputError, match="not a camera path"):
        detect_format(tmp_path / "four.txt")


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("0 1\n0 1\n", "expected 3 lines"),
        ("0 1\n0 x\n0 1\n", "line 2: expected numbers"),
        ("0 1\n0 nan\n0 1\n", "line 2: values must be finite"),
        ("0 1\n0 1\n5\n", "line 3: needs at least 2 values"),
    ],
)
@pytest.mark.parametrize("fmt", ["trajectorycrafter", "viewcrafter"])
def test_malformed(tmp_path, fmt, text, match):
    (tmp_path / "traj.txt").write_text(text)
    with pytest.raises(InputError, match=match) as e:
        read_cameras(tmp_path / "traj.txt", fmt, ImportContext(subject_depth=DEPTH))
    assert str(tmp_path / "traj.txt") in str(e.value) and "\n" not in str(e.value)
