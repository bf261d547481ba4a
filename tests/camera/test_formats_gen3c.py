"""GEN3C GUI camera path JSON: keyframes written as CameraPath::save writes them read back as the known path
(linear spline, one frame per keyframe), the B-spline orders and loop follow eval_camera_path, malformed
files give one line."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from gsdit.camera import look_at, rotation_about_axis
from gsdit.camera.formats import ImportContext, detect_format, read_cameras
from gsdit.camera.formats.common import quat_xyzw_to_rotation, rotation_to_quat_xyzw
from gsdit.camera.formats.gen3c import DEFAULT_SIZE
from gsdit.errors import InputError

W, H, T = 640, 360, 24
P = np.array([0.3, -0.2, 4.0])


def known_path() -> tuple[np.ndarray, np.ndarray]:  # [T,4,4] OpenCV c2w, [T,3,3] square centred K
    c2w, K = [], []
    for t in range(T):
        a = t / (T - 1)
        eye = P + np.array([2.5 * math.sin(1.2 * a - 0.6), -0.4 - 0.6 * a, -3.5 + a])
        M = look_at(eye, P)
        M[:3, :3] = M[:3, :3] @ rotation_about_axis([0, 0, 1], 0.3 * a)
        f = 400.0 + 300.0 * a
        c2w.append(M)
        K.append([[f, 0, W / 2], [0, f, H / 2], [0, 0, 1]])
    return np.array(c2w), np.array(K)


def project(c2w: np.ndarray, K: np.ndarray, X: np.ndarray) -> np.ndarray:  # [T,2]
    Xc = np.einsum("tji,tj->ti", c2w[:, :3, :3], X[None] - c2w[:, :3, 3])
    uv = np.einsum("tij,tj->ti", K, Xc)
    return uv[:, :2] / uv[:, 2:]


def gen3c_json(c2w, K, order=1, loop=False, duration=3.0, flip=()) -> dict:
    """As CameraPath::save: R = quat(mat3(c2w)) stored [x, y, z, w], T the centre, fov vertical degrees,
    timestamps made equidistant (make_keyframe_timestamps_equidistant)."""
    n = len(c2w)
    path = []
    for i in range(n):
        q = Rotation.from_matrix(c2w[i, :3, :3]).as_quat()  # scalar-last: x, y, z, w
        if i in flip:
            q = -q
        fov = math.degrees(2 * math.atan(0.5 * H / K[i, 1, 1]))
        path.append(
            {"R": q.tolist(), "T": c2w[i, :3, 3].tolist(), "fov": fov, "timestamp": duration * (i + 1) / n}
        )
    return {"duration_seconds": duration, "loop": loop, "path": path, "spline_order": order, "time": 0.0}


def write(tmp_path, data, name="gen3c_path.json"):
    f = tmp_path / name
    f.write_text(json.dumps(data))
    return f


def test_reads_keyframes_linear(tmp_path):
    c2w, K = known_path()
    f = write(tmp_path, gen3c_json(c2w, K, order=1, flip=(3, 8)))
    assert detect_format(f).name == "gen3c"
    (traj,) = read_cameras(f, ctx=ImportContext(width=W, height=H))
    assert traj.mode == "global" and traj.time is None and len(traj) == T
    np.testing.assert_allclose(traj.c2w, c2w, atol=1e-9)
    np.testing.assert_allclose(traj.K, K, atol=1e-9)
    np.testing.assert_allclose(project(traj.c2w, traj.K, P), np.tile([W / 2, H / 2], (T, 1)), atol=1e-6)


def test_samples_at_the_clip_length(tmp_path):
    c2w, K = known_path()
    f = write(tmp_path, gen3c_json(c2w, K, order=1))
    (traj,) = read_cameras(f, ctx=ImportContext(num_frames=2 * T - 1, width=W, height=H))
    assert len(traj) == 2 * T - 1
    np.testing.assert_allclose(traj.c2w[::2], c2w, atol=1e-9)
    mid = (c2w[3, :3, 3] + c2w[4, :3, 3]) / 2
    np.testing.assert_allclose(traj.c2w[7, :3, 3], mid, atol=1e-12)


def test_cubic_is_a_b_spline(tmp_path):
    """A uniform cubic B-spline reproduces a linear motion away from the clamped ends (centre and fov)."""
    c2w, K = known_path()
    c2w[:, :3, :3] = c2w[0, :3, :3]
    c2w[:, :3, 3] = np.array([0.1, 0.2, 0.3]) * np.arange(T)[:, None]
    fov = np.linspace(40, 70, T)
    K[:, 0, 0] = K[:, 1, 1] = 0.5 * H / np.tan(np.radians(fov) / 2)
    f = write(tmp_path, gen3c_json(c2w, K, order=3))
    N = 101
    (traj,) = read_cameras(f, ctx=ImportContext(num_frames=N, width=W, height=H))
    s = np.linspace(0, 1, N) * (T - 1)  # keyframe coordinate of each frame
    inner = (s >= 1) & (s <= T - 2)
    np.testing.assert_allclose(traj.c2w[inner, :3, 3], np.array([0.1, 0.2, 0.3]) * s[inner, None], atol=1e-9)
    fov_back = np.degrees(2 * np.arctan(0.5 * H / traj.K[inner, 1, 1]))
    np.testing.assert_allclose(fov_back, 40 + 30 * s[inner] / (T - 1), atol=1e-9)
    np.testing.assert_allclose(traj.c2w[:, :3, :3], np.repeat(c2w[:1, :3, :3], N, 0), atol=1e-9)
    assert np.linalg.norm(traj.c2w[0, :3, 3] - c2w[0, :3, 3]) > 1e-3  # not interpolating at the ends


def test_loop_returns_to_the_first_keyframe(tmp_path):
    c2w, K = known_path()
    f = write(tmp_path, gen3c_json(c2w, K, order=1, loop=True))
    (traj,) = read_cameras(f, ctx=ImportContext(num_frames=T + 1, width=W, height=H))
    np.testing.assert_allclose(traj.c2w[-1], c2w[0], atol=1e-9)
    np.testing.assert_allclose(traj.c2w[:T], c2w, atol=1e-9)


def test_default_size_and_invalid_timestamps(tmp_path, caplog):
    c2w, K = known_path()
    data = gen3c_json(c2w, K, order=1)
    for k in data["path"]:
        k.pop("timestamp")  # GEN3C spaces them evenly
    (traj,) = read_cameras(write(tmp_path, data))
    np.testing.assert_allclose(traj.c2w, c2w, atol=1e-9)
    np.testing.assert_allclose(traj.K[:, 1, 1], K[:, 1, 1] * DEFAULT_SIZE[1] / H, rtol=1e-9)
    assert "even spacing" in caplog.text


def _edit(edit):
    c2w, K = known_path()
    data = gen3c_json(c2w, K)
    edit(data)
    return data


MALFORMED = {
    "quaternion_length": (_edit(lambda d: d["path"][2]["R"].pop()), r"path\[2\].R \(quaternion"),
    "quaternion_zero": (
        _edit(lambda d: d["path"][4].__setitem__("R", [0, 0, 0, 0])),
        r"path\[4\].R must be a non-zero",
    ),
    "quaternion_words": (
        _edit(lambda d: d["path"][1].__setitem__("R", "identity")),
        r"path\[1\].R \(quaternion",
    ),
    "nan_position": (
        _edit(lambda d: d["path"][5]["T"].__setitem__(1, float("nan"))),
        r"path\[5\].T has non-finite",
    ),
    "missing_fov": (_edit(lambda d: d["path"][0].pop("fov")), r"path\[0\]: missing 'fov'"),
    "zero_fov": (_edit(lambda d: d["path"][3].__setitem__("fov", 0)), r"path\[3\].fov must be positive"),
    "spline_order": (_edit(lambda d: d.__setitem__("spline_order", 5)), r"spline_order must be"),
    "empty_path": (_edit(lambda d: d.__setitem__("path", [])), r"'path' must be a non-empty"),
}


@pytest.mark.parametrize("case", sorted(MALFORMED))
def test_malformed_one_line(tmp_path, case):
    data, match = MALFORMED[case]
    f = write(tmp_path, data)
    with pytest.raises(InputError, match=match) as e:
        read_cameras(f, "gen3c")
    assert str(f) in str(e.value) and "\n" not in str(e.value)


def test_quaternion_helpers_match_scipy():
    rng = np.random.default_rng(3)
    for q in rng.normal(size=(50, 4)):
        R = quat_xyzw_to_rotation(q * 3.0, "q")  # normalised first, as glm's to_mat3(normalize(q))
        np.testing.assert_allclose(R, Rotation.from_quat(q).as_matrix(), atol=1e-12)
        back = rotation_to_quat_xyzw(R)
        np.testing.assert_allclose(np.abs(back @ (q / np.linalg.norm(q))), 1.0, atol=1e-12)
        assert back[3] >= 0
    for R in [np.diag([1.0, -1, -1]), np.diag([-1.0, 1, -1]), np.diag([-1.0, -1, 1])]:  # 180° turns
        np.testing.assert_allclose(quat_xyzw_to_rotation(rotation_to_quat_xyzw(R), "q"), R, atol=1e-12)
