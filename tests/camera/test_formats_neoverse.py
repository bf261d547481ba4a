"""NeoVerse trajectory JSON: keyframed operations against a transcription of NeoVerse's composition, sparse
matrices and npz files of a known path, zoom_ratio → K, modes, and malformed files."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.spatial.transform import Rotation, Slerp

from gsdit.camera.formats import ImportContext, detect_format, formats, read_cameras
from gsdit.camera.se3 import look_at
from gsdit.camera.trajectory import validate_trajectory
from gsdit.errors import InputError

K = np.array([[600.0, 0.0, 320.0], [0.0, 610.0, 240.0], [0.0, 0.0, 1.0]])
SUBJECT = np.array([0.2, -0.1, 3.0])


# --- NeoVerse's keyframe code, transcribed (diffsynth/utils/auxiliary.py) --------------------------------


def their_op(kind, distance=0.1, orbit_radius=0.5, angle=30):
    a = np.deg2rad(angle)
    P = np.eye(4)
    moves = {"move_left": (0, -1), "move_right": (0, 1), "push_in": (2, 1), "pull_out": (2, -1),
             "boom_up": (1, -1), "boom_down": (1, 1)}  # fmt: skip
    if kind in moves:
        i, s = moves[kind]
        P[i, 3] = s * distance
    elif kind in ("orbit_left", "orbit_right"):
        th = -a if kind == "orbit_left" else a
        P[0, 3], P[2, 3] = orbit_radius * np.sin(th), orbit_radius * (1 - np.cos(th))
        P[0, 0], P[0, 2], P[2, 0], P[2, 2] = np.cos(th), -np.sin(th), np.sin(th), np.cos(th)
    elif kind in ("pan_left", "pan_right"):
        th = -a if kind == "pan_left" else a
        P[0, 0], P[0, 2], P[2, 0], P[2, 2] = np.cos(th), np.sin(th), -np.sin(th), np.cos(th)
    elif kind in ("tilt_up", "tilt_down"):
        th = a if kind == "tilt_up" else -a
        P[1, 1], P[1, 2], P[2, 1], P[2, 2] = np.cos(th), -np.sin(th), np.sin(th), np.cos(th)
    return P


def their_compose(keyframes, n):
    acc, times, poses = np.eye(4), [], []
    for kf in keyframes:
        frame, ops = next(iter(kf.items()))
        delta = np.eye(4)
        for op in ops:
            kind, params = next(iter(op.items()))
            delta = delta @ their_op(kind, params.get("distance", 0.1), params.get("orbit_radius", 0.5),
                                     params.get("angle", 30))  # fmt: skip
        acc = acc @ delta
        times.append(int(frame) / (n - 1))
        poses.append(acc.copy())
    u = np.linspace(0, 1, n)
    rots = Slerp(times, Rotation.from_matrix([p[:3, :3] for p in poses]))(u).as_matrix()
    pos = np.array([np.interp(u, times, [p[i, 3] for p in poses]) for i in range(3)]).T
    out = np.tile(np.eye(4), (n, 1, 1))
    out[:, :3, :3], out[:, :3, 3] = rots, pos
    return out


def known_path(n=24):
    """A camera sliding right, up and forward while keeping SUBJECT in view (OpenCV, world = first camera)."""
    return np.stack([look_at([0.05 * t, -0.02 * t, 0.04 * t], SUBJECT) for t in range(n)])


def write(path, data):
    path.write_text(json.dumps(data, indent=2))
    return path


def pixels(traj, K_t, X):
    Xc = np.einsum("tji,tj->ti", traj.c2w[:, :3, :3], X - traj.c2w[:, :3, 3])  # inv(c2w)·X per frame
    x = np.einsum("tij,tj->ti", K_t, Xc)
    return x[:, :2] / x[:, 2:]


# --- tests ----------------------------------------------------------------------------------------------


def test_keyframes_match_their_composition(tmp_path):
    kfs = [
        {"0": [{"static": {}}]},
        {"20": [{"orbit_left": {"angle": 12, "orbit_radius": 1.5}}, {"tilt_up": {"angle": 5}}]},
        {"35": [{"push_in": {"distance": 0.3}}, {"pan_right": {"angle": 20}}]},
        {"48": [{"boom_up": {}}, {"move_left": {"distance": 0.2}}, {"orbit_right": {}}, {"tilt_down": {}}]},
    ]
    path = write(tmp_path / "t.json", {"name": "kf", "mode": "relative", "num_frames": 49, "keyframes": kfs})
    assert detect_format(path).name == "neoverse"
    (traj,) = read_cameras(path)
    assert traj.name == "kf" and traj.mode == "relative" and len(traj) == 49 and traj.K is None
    validate_trajectory(traj, num_frames=49)
    np.testing.assert_allclose(traj.c2w, their_compose(kfs, 49), atol=1e-9)


@pytest.mark.parametrize(
    ("op", "check"),
    [
        ("pan_right", lambda T: T[0, 2] > 0.4),  # looks right
        ("pan_left", lambda T: T[0, 2] < -0.4),
        ("tilt_up", lambda T: T[1, 2] < -0.4),  # looks up
        ("tilt_down", lambda T: T[1, 2] > 0.4),
        ("move_right", lambda T: T[0, 3] > 0),
        ("boom_up", lambda T: T[1, 3] < 0),
        ("push_in", lambda T: T[2, 3] > 0),
        ("pull_out", lambda T: T[2, 3] < 0),
        ("orbit_right", lambda T: T[0, 3] > 0 and T[0, 2] < 0),  # moves right, looks left (at the centre)
        ("orbit_left", lambda T: T[0, 3] < 0 and T[0, 2] > 0),
    ],
)
def test_operation_directions(tmp_path, op, check):
    kfs = [{"0": [{"static": {}}]}, {"80": [{op: {}}]}]
    (traj,) = read_cameras(write(tmp_path / "t.json", {"keyframes": kfs}))
    assert len(traj) == 81 and check(traj.c2w[-1])


def test_defaults_are_those_of_their_json_reader(tmp_path):
    kfs = [{"0": [{"static": {}}]}, {"10": [{"orbit_right": {}}]}]
    (traj,) = read_cameras(write(tmp_path / "t.json", {"num_frames": 11, "keyframes": kfs}))
    a = np.radians(30.0)
    np.testing.assert_allclose(traj.c2w[-1, :3, 3], [0.5 * np.sin(a), 0, 0.5 * (1 - np.cos(a))], atol=1e-12)
    centre = np.array([0.0, 0.0, 0.5])  # the orbit keeps the point orbit_radius ahead in view
    X = traj.c2w[-1, :3, :3].T @ (centre - traj.c2w[-1, :3, 3])
    np.testing.assert_allclose(X[:2], 0.0, atol=1e-12)


def test_sparse_known_path_with_zoom(tmp_path):
    c2w = known_path()
    data = {"mode": "global", "num_frames": 24, "zoom_ratio": 1.5,
            "trajectory": {"frame_indices": list(range(24)), "frame_matrices": c2w.tolist()}}  # fmt: skip
    (traj,) = read_cameras(write(tmp_path / "t.json", data), ctx=ImportContext(K=K))
    assert traj.mode == "global"
    np.testing.assert_allclose(traj.c2w, c2w, atol=1e-12)
    ratio = np.linspace(1.0, 1.5, 24)
    np.testing.assert_allclose(traj.K[:, 0, 0], 600.0 * ratio, atol=1e-9)
    np.testing.assert_allclose(traj.K[:, 1, 1], 610.0 * ratio, atol=1e-9)
    np.testing.assert_allclose(traj.K[:, :2, 2], np.tile([320.0, 240.0], (24, 1)), atol=1e-12)
    np.testing.assert_allclose(pixels(traj, traj.K, SUBJECT), np.tile([320.0, 240.0], (24, 1)), atol=1e-6)
    with pytest.raises(InputError, match="zoom_ratio 1.5 .* needs the clip's K"):
        read_cameras(tmp_path / "t.json")


def test_sparse_keyframes_interpolated(tmp_path):
    c2w = known_path(3)
    data = {"num_frames": 21, "trajectory": {"frame_indices": [0, 4, 8], "frame_matrices": c2w.tolist()}}
    (traj,) = read_cameras(write(tmp_path / "t.json", data))
    assert len(traj) == 21
    np.testing.assert_allclose(traj.c2w[[0, 10, 20]], c2w, atol=1e-9)  # indices are normalised by the last


def test_npz_beside_the_json(tmp_path):
    c2w = known_path()
    np.savez(tmp_path / "cams.npz", frame_indices=np.arange(24), frame_matrices=c2w.astype(np.float32))
    path = write(tmp_path / "t.json", {"num_frames": 24, "trajectory": {"file": "cams.npz"}})
    (traj,) = read_cameras(path)
    np.testing.assert_allclose(traj.c2w, c2w, atol=1e-6)
    # NeoVerse's own example names the npz from its working directory; the file beside the JSON is used
    write(tmp_path / "u.json", {"num_frames": 24, "trajectory": {"file": "examples/trajectories/cams.npz"}})
    np.testing.assert_allclose(read_cameras(tmp_path / "u.json")[0].c2w, c2w, atol=1e-6)


def test_resampled_to_the_clip(tmp_path):
    kfs = [{"0": [{"static": {}}]}, {"80": [{"pan_left": {"angle": 20}}]}]
    (traj,) = read_cameras(write(tmp_path / "t.json", {"keyframes": kfs}), ctx=ImportContext(num_frames=41))
    assert len(traj) == 41
    np.testing.assert_allclose(traj.c2w[-1], their_compose(kfs, 81)[-1], atol=1e-12)


def test_detection_does_not_claim_others(tmp_path):
    nerf = {"camera_type": "perspective", "keyframes": [{"matrix": [1] * 16, "fov": 50}], "camera_path": []}
    gsdit = {
        "format": "gsdit-trajectory",
        "version": 1,
        "mode": "relative",
        "keyframes": [{"0": []}],
        "frames": [],
    }
    detect = formats()["neoverse"].detect
    for i, data in enumerate([nerf, gsdit, {"keyframes": [{"matrix": []}]}, {"trajectory": "pan"}]):
        path = write(tmp_path / f"o{i}.json", data)
        assert not detect(path, path.read_text())


KF = [{"0": [{"static": {}}]}, {"80": [{"pan_left": {}}]}]


@pytest.mark.parametrize(
    ("data", "match"),
    [
        ({"mode": "orbit", "keyframes": KF}, "mode must be 'relative' or 'global'"),
        ({"num_frames": 0, "keyframes": KF}, "num_frames must be an integer >= 2"),
        ({"zoom_ratio": -1, "keyframes": KF}, "zoom_ratio must be a finite positive number"),
        ({"name": "x"}, "needs 'keyframes' or 'trajectory'"),
        ({"keyframes": KF[:1]}, "at least 2 keyframes"),
        ({"keyframes": [KF[0], {"40": [{"pan_left": {}}]}]}, "the first keyframe must be 0 and the last 80"),
        ({"keyframes": [KF[0], {"x": []}]}, r"keyframes\[1\]: key must be an integer"),
        ({"keyframes": [KF[0], {"90": [{"pan_left": {}}]}]}, "frame 90 lies outside"),
        ({"keyframes": [KF[1], KF[0]]}, "does not come after"),
        ({"keyframes": [KF[0], {"80": [{"zoom_in": {}}]}]}, "unknown operation 'zoom_in'"),
        ({"keyframes": [KF[0], {"80": [{"pan_left": {"angel": 3}}]}]}, "unknown parameter 'angel'"),
        ({"keyframes": [KF[0], {"80": [{"pan_left": {"angle": "3"}}]}]}, r"pan_left\.angle must be a finite"),
        ({"keyframes": [KF[0], {"80": []}]}, "operations must be a non-empty list"),
        ({"trajectory": {"frame_indices": [0, 1]}}, "missing 'frame_matrices'"),
        (
            {"trajectory": {"frame_indices": [0, 5], "frame_matrices": [np.eye(4).tolist()]}},
            r"must be \[2,4,4\]",
        ),
        ({"trajectory": {"frame_indices": [1, 5], "frame_matrices": [np.eye(4).tolist()] * 2}}, "start at 0"),
        (
            {
                "trajectory": {
                    "frame_indices": [0, 5],
                    "frame_matrices": [np.eye(4).tolist(), (2 * np.eye(4)).tolist()],
                }
            },
            r"frame_matrices\[1\] is not a rigid c2w",
        ),  # fmt: skip
        (
            {
                "trajectory": {
                    "frame_indices": [0, 5],
                    "frame_matrices": [np.eye(4).tolist(), [[float("nan")] * 4] * 4],
                }
            },
            r"frame_matrices\[1\] has non-finite values",
        ),  # fmt: skip
        ({"trajectory": {"file": "../x.npz"}}, "leaves its folder"),
        ({"trajectory": {"file": "missing.npz"}}, "not found"),
    ],
)
def test_malformed(tmp_path, data, match):
    path = tmp_path / "t.json"
    path.write_text(json.dumps(data))
    with pytest.raises(InputError, match=match) as e:
        read_cameras(path, "neoverse")
    assert str(path) in str(e.value) and "\n" not in str(e.value)


def test_npz_malformed(tmp_path):
    path = write(tmp_path / "t.json", {"trajectory": {"file": "c.npz"}})
    np.savez(tmp_path / "c.npz", frame_indices=np.arange(3))
    with pytest.raises(InputError, match="missing array 'frame_matrices'"):
        read_cameras(path)
    np.savez(
        tmp_path / "c.npz", frame_indices=np.array([0, 1], dtype=object), frame_matrices=np.zeros((2, 4, 4))
    )
    with pytest.raises(InputError, match="not a readable .npz"):
        read_cameras(path)
    (tmp_path / "c.npz").write_bytes(b"not a zip")
    with pytest.raises(InputError, match="not a readable .npz"):
        read_cameras(path)


I3, I4 = np.eye(3).tolist(), np.eye(4).tolist()
RE10K_LINE = "0 0.5 0.9 0.5 0.5 0 0 1 0 0 0 0 1 0 0 0 0 1 0\n"
OTHERS = {
    "re10k.txt": "https://www.youtube.com/watch?v=x\n" + RE10K_LINE * 3,
    "transforms.json": json.dumps({"fl_x": 500, "frames": [{"file_path": "a.png", "transform_matrix": I4}]}),
    "camera_path.json": json.dumps(
        {"render_height": 480, "keyframes": [{"matrix": "[]", "fov": 50}], "camera_path": [{"fov": 50}]}
    ),
    "gen3c.json": json.dumps({"loop": False, "path": [{"R": [0, 0, 0, 1], "T": [0, 0, 0], "fov": 50}]}),
    "cam_info.json": json.dumps({"intrinsic": I3, "extrinsic": [I4]}),
    "gsdit.json": json.dumps({"format": "gsdit-trajectory", "version": 1, "frames": [{"c2w": I4}]}),
}


@pytest.mark.parametrize("name", sorted(OTHERS))
def test_detectors_of_these_formats_decline_the_others(tmp_path, name):
    path = tmp_path / name
    path.write_text(OTHERS[name])
    head = path.read_text()
    for fmt in ("recammaster", "trajectorycrafter", "viewcrafter", "neoverse", "das"):
        assert not formats()[fmt].detect(path, head), (fmt, name)
