"""Camera module: intrinsics helpers, SE(3), presets (arcball protocol, dolly zoom), trajectory.json."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from paths import DATA
from scipy.spatial.transform import Rotation

from gsdit.camera import (
    ARCBALL_DIRECTIONS,
    K_from_fov,
    Trajectory,
    arcball,
    crop_K,
    default_K,
    dolly_zoom,
    interpolate_se3,
    invert_se3,
    is_rigid,
    load_K,
    load_trajectory,
    look_at,
    make_trajectory,
    orbit,
    preview_trajectory,
    rotation_about_axis,
    save_trajectory,
    scale_K,
    static,
    transform_points,
    validate_K,
    validate_trajectory,
    zoom,
)
from gsdit.camera.preview import estimate_pivot
from gsdit.errors import InputError

PIVOT = np.array([0.0, 0.0, 2.0])
S = 1.0 / math.sqrt(2.0)
# Unit image-plane directions, written out by hand (left = −x, up = −y).
DIRS = {
    "left": (-1.0, 0.0),
    "right": (1.0, 0.0),
    "up": (0.0, -1.0),
    "down": (0.0, 1.0),
    "up-left": (-S, -S),
    "up-right": (S, -S),
    "down-left": (-S, S),
    "down-right": (S, S),
}


def project(c2w: np.ndarray, K: np.ndarray, X: np.ndarray) -> np.ndarray:
    """Pixel coordinates of points X [N,3] (parent frame) seen by camera (c2w, K): K · Rᵀ(X − c) / z."""
    x = (X - c2w[:3, 3]) @ c2w[:3, :3]
    uv = x @ K.T
    return uv[:, :2] / uv[:, 2:3]


def random_pose(rng: np.random.Generator) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = Rotation.from_rotvec(rng.normal(size=3)).as_matrix()
    T[:3, 3] = rng.normal(size=3)
    return T


# ---------------------------------------------------------------- arcball / orbit


def test_arcball_direction_order():
    assert ARCBALL_DIRECTIONS == tuple(DIRS)


@pytest.mark.parametrize("direction", list(DIRS))
def test_arcball_exact_geometry(direction):
    T, deg = 49, 30.0
    traj = arcball(direction, T)
    assert traj.mode == "relative" and len(traj) == T and traj.name == f"arcball-{direction}-30"
    d = np.array([*DIRS[direction], 0.0])
    c2w = traj.c2w
    assert is_rigid(c2w, tol=1e-12)
    # θ(t) = DEG (1 − |2t/(T−1) − 1|): identity at both ends, DEG at the middle, DEG/2 at the quarters.
    np.testing.assert_allclose(c2w[0], np.eye(4), atol=1e-15)
    np.testing.assert_allclose(c2w[-1], np.eye(4), atol=1e-15)
    for t in range(T):
        theta = math.radians(deg * (1.0 - abs(2.0 * t / (T - 1) - 1.0)))
        R, c = c2w[t, :3, :3], c2w[t, :3, 3]
        angle = math.acos(np.clip((np.trace(R) - 1) / 2, -1, 1))
        assert angle == pytest.approx(theta, abs=1e-7)
        # Centre on the sphere of radius 2 about the pivot, at p + 2(sin θ d − cos θ ẑ).
        np.testing.assert_allclose(np.linalg.norm(c - PIVOT), 2.0, atol=1e-12)
        np.testing.assert_allclose(
            c, PIVOT + 2 * (math.sin(theta) * d - math.cos(theta) * np.array([0, 0, 1])), atol=1e-12
        )
        # The optical axis passes through the pivot.
        np.testing.assert_allclose(c + 2.0 * R[:, 2], PIVOT, atol=1e-12)
    mid = c2w[T // 2]
    assert math.degrees(math.acos((np.trace(mid[:3, :3]) - 1) / 2)) == pytest.approx(30.0, abs=1e-9)
    c = mid[:3, 3]
    # Moves towards the image direction: "left" decreases x, "up" decreases y, no sideways drift.
    assert np.dot(c[:2], d[:2]) == pytest.approx(2 * math.sin(math.radians(30)), abs=1e-12)
    assert abs(c[0] * d[1] - c[1] * d[0]) < 1e-12
    if "left" in direction:
        assert c[0] < -0.1
    if "right" in direction:
        assert c[0] > 0.1
    if "up" in direction:
        assert c[1] < -0.1
    if "down" in direction:
        assert c[1] > 0.1
    # The new camera sees the pivot at the principal point.
    K = default_K(512, 320)
    np.testing.assert_allclose(project(mid, K, PIVOT[None]), [[256.0, 160.0]], atol=1e-9)
    assert estimate_pivot(c2w) == pytest.approx(PIVOT, abs=1e-9)


@pytest.mark.parametrize("direction", ["left", "right", "up", "down"])
def test_arcball_matches_look_at_for_axis_directions(direction):
    c2w = arcball(direction, 21, degrees=40).c2w[10]
    np.testing.assert_allclose(look_at(c2w[:3, 3], PIVOT), c2w, atol=1e-12)


def test_arcball_even_length_and_single_frame():
    c2w = arcball("up", 50, degrees=30).c2w
    expected = math.radians(30 * (1 - 1 / 49))
    for t in (24, 25):
        assert Rotation.from_matrix(c2w[t, :3, :3]).magnitude() == pytest.approx(expected, abs=1e-9)
    np.testing.assert_allclose(c2w[24], c2w[25], atol=1e-12)  # symmetric about the (absent) peak
    np.testing.assert_array_equal(arcball("left", 1).c2w, np.eye(4)[None])
    np.testing.assert_array_equal(orbit("left", 1, 20).c2w, np.eye(4)[None])


def test_orbit_monotone():
    traj = orbit("down-right", 33, 45.0)
    assert traj.name == "orbit-down-right-45"
    angles = np.array([Rotation.from_matrix(R).magnitude() for R in traj.c2w[:, :3, :3]])
    assert np.all(np.diff(angles) > 0)
    assert angles[0] == 0.0 and angles[-1] == pytest.approx(math.radians(45), abs=1e-12)
    np.testing.assert_allclose(np.linalg.norm(traj.c2w[:, :3, 3] - PIVOT, axis=1), 2.0, atol=1e-12)
    assert traj.c2w[-1, 0, 3] > 0 and traj.c2w[-1, 1, 3] > 0


# ---------------------------------------------------------------- dolly zoom / zoom / static


def test_dolly_zoom_keeps_subject_plane():
    K = np.array([[500.0, 0.0, 320.0], [0.0, 480.0, 240.0], [0.0, 0.0, 1.0]])
    d0, T = 3.0, 17
    traj = dolly_zoom(0.6, T, K, subject_depth=d0)
    assert traj.name == "dolly-zoom-0.6" and traj.K.shape == (T, 3, 3)
    rng = np.random.default_rng(1)
    on = np.c_[rng.uniform(-1.5, 1.5, (50, 2)), np.full(50, d0)]
    ref = project(np.eye(4), K, on)
    for t in range(T):
        assert is_rigid(traj.c2w[t], tol=1e-12)
        np.testing.assert_allclose(traj.c2w[t, :3, :3], np.eye(3))
        assert traj.c2w[t, 2, 3] == pytest.approx(0.6 * d0 * t / (T - 1), abs=1e-12)
        np.testing.assert_allclose(traj.K[t, :2, 2], [320.0, 240.0])  # principal point unchanged
        np.testing.assert_allclose(project(traj.c2w[t], traj.K[t], on), ref, atol=1e-9)
    # Off the subject plane the image changes: nearer content grows, farther content shrinks.
    for depth, grows in ((0.5 * d0, True), (2.0 * d0, False)):
        off = np.c_[on[:, :2], np.full(50, depth)]
        r0 = np.linalg.norm(project(np.eye(4), K, off) - K[:2, 2], axis=1)
        r1 = np.linalg.norm(project(traj.c2w[-1], traj.K[-1], off) - K[:2, 2], axis=1)
        assert np.all(r1 > r0 * 1.05) if grows else np.all(r1 < r0 * 0.95)
    # Negative fraction: moving away with a longer lens.
    back = dolly_zoom(-0.5, 5, K, subject_depth=d0)
    assert back.c2w[-1, 2, 3] == pytest.approx(-1.5) and back.K[-1, 0, 0] == pytest.approx(750.0)


def test_dolly_zoom_bad_arguments():
    K = default_K(64, 48)
    with pytest.raises(InputError, match="subject depth"):
        dolly_zoom(0.5, 9, K, subject_depth=None)
    with pytest.raises(InputError, match="fraction must be < 1"):
        dolly_zoom(1.0, 9, K, subject_depth=2.0)
    with pytest.raises(InputError, match="must be positive"):
        dolly_zoom(0.5, 9, K, subject_depth=-1.0)


def test_zoom_and_static():
    K = K_from_fov(640, 480, 60)
    traj = zoom(2.5, 11, K)
    f0 = K[0, 0]
    np.testing.assert_allclose(traj.K[:, 0, 0], f0 * (1 + 1.5 * np.arange(11) / 10), rtol=1e-15)
    np.testing.assert_allclose(traj.K[:, 1, 1], traj.K[:, 0, 0])
    np.testing.assert_allclose(traj.K[:, :2, 2], np.tile([320.0, 240.0], (11, 1)))
    np.testing.assert_array_equal(traj.c2w, np.tile(np.eye(4), (11, 1, 1)))
    st = static(7)
    assert st.K is None and st.name == "static"
    np.testing.assert_array_equal(st.c2w, np.tile(np.eye(4), (7, 1, 1)))
    np.testing.assert_array_equal(st.intrinsics(K), np.tile(K, (7, 1, 1)))
    with pytest.raises(InputError, match="zoom factor"):
        zoom(0.0, 5, K)


# ---------------------------------------------------------------- preset strings


def test_make_trajectory_specs(tmp_path):
    K = default_K(320, 240)
    tr = make_trajectory("arcball:up-left", 49, K, 320, 240)
    assert tr.name == "arcball-up-left-30"
    np.testing.assert_allclose(tr.c2w, arcball("up-left", 49).c2w)
    tr = make_trajectory("arcball:down:15", 9, None, 320, 240)
    assert Rotation.from_matrix(tr.c2w[4, :3, :3]).magnitude() == pytest.approx(math.radians(15))
    assert make_trajectory("orbit:left:45", 9, K, 320, 240).name == "orbit-left-45"
    assert make_trajectory("dolly-zoom:0.5", 9, K, 320, 240, subject_depth=2.0).name == "dolly-zoom-0.5"
    assert make_trajectory("zoom:2", 9, K, 320, 240).K[-1, 0, 0] == pytest.approx(2 * K[0, 0])
    assert make_trajectory("static", 9, K, 320, 240).name == "static"
    path = tmp_path / "mine.json"
    save_trajectory(orbit("up", 9, 10), path)
    loaded = make_trajectory(str(path), 9, K, 320, 240)
    np.testing.assert_array_equal(loaded.c2w, orbit("up", 9, 10).c2w)


@pytest.mark.parametrize(
    "spec, message",
    [
        ("foo", "unknown camera preset 'foo'; expected one of arcball:DIR[:DEG]"),
        ("arcball:sideways", "arcball direction 'sideways'"),
        ("arcball", "camera preset 'arcball': expected arcball:DIR[:DEG]"),
        ("arcball:left:abc", "angle DEG must be a number, got 'abc'"),
        ("arcball:left:nan", "must be finite"),
        ("orbit:left", "expected orbit:DIR:DEG"),
        ("zoom:x", "FACTOR must be a number"),
        ("static:3", "static (no arguments)"),
        ("dolly-zoom:0.5", "subject depth"),
        ("missing.json", "trajectory file missing.json not found"),
    ],
)
def test_make_trajectory_errors(spec, message):
    with pytest.raises(InputError) as e:
        make_trajectory(spec, 9, default_K(320, 240), 320, 240)
    assert message in str(e.value) and "\n" not in str(e.value)


# ---------------------------------------------------------------- trajectory.json


def _traj(rng, T=6, with_K=True, with_time=True, mode="relative"):
    return Trajectory(
        c2w=np.stack([random_pose(rng) for _ in range(T)]),
        K=np.stack([K_from_fov(640, 480, rng.uniform(30, 90)) for _ in range(T)]) if with_K else None,
        time=rng.uniform(0, T - 1, T) if with_time else None,
        mode=mode,
        name="random",
    )


def test_json_round_trip_exact_and_schema(tmp_path):
    rng = np.random.default_rng(2)
    traj = _traj(rng)
    path = tmp_path / "trajectory.json"
    save_trajectory(traj, path)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["trajectory.json"]  # no partial leftovers
    back = load_trajectory(path)
    np.testing.assert_array_equal(back.c2w, traj.c2w)
    np.testing.assert_array_equal(back.K, traj.K)
    np.testing.assert_array_equal(back.time, traj.time)
    assert (back.mode, back.name) == ("relative", "random")

    raw = json.loads(path.read_text())
    assert raw["format"] == "gsdit-trajectory" and raw["version"] == 1 and raw["mode"] == "relative"
    assert set(raw) <= {"format", "version", "mode", "frames", "name"}
    assert len(raw["frames"]) == 6
    for fr, c2w in zip(raw["frames"], traj.c2w, strict=True):
        assert set(fr) == {"c2w", "K", "time"}
        assert len(fr["c2w"]) == 4 and all(len(r) == 4 for r in fr["c2w"])
        assert len(fr["K"]) == 3 and all(len(r) == 3 for r in fr["K"])
        assert isinstance(fr["time"], float)
        assert fr["c2w"] == c2w.tolist()

    # Optional fields stay optional; a hand-written minimal file loads with the file stem as name.
    path2 = tmp_path / "plain.json"
    frames = [{"c2w": np.eye(4).tolist()} for _ in range(3)]
    path2.write_text(
        json.dumps({"format": "gsdit-trajectory", "version": 1, "mode": "global", "frames": frames})
    )
    plain = load_trajectory(path2, num_frames=3)
    assert plain.K is None and plain.time is None and plain.mode == "global" and plain.name == "plain"


def _write(path: Path, frames=None, **top) -> Path:
    doc = {"format": "gsdit-trajectory", "version": 1, "mode": "relative"}
    doc.update(top)
    doc["frames"] = frames if frames is not None else [{"c2w": np.eye(4).tolist()} for _ in range(4)]
    path.write_text(json.dumps(doc))
    return path


@pytest.mark.parametrize(
    "kind, message",
    [
        ("nan", "frame 2: c2w has non-finite values"),
        ("scaled", "frame 1: c2w is not a rigid transform"),
        ("reflect", "frame 3: c2w is not a rigid transform"),
        ("lastrow", "frame 0: c2w is not a rigid transform"),
        ("count", "has 4 frames, the clip has 49"),
        ("format", "format must be 'gsdit-trajectory', got 'something'"),
        ("version", "unsupported version 2"),
        ("mode", "unknown mode 'sideways'"),
        ("notjson", "is not valid JSON"),
        ("shape", "frame 1: c2w must be a 4x4 nested list of numbers"),
        ("badK", "frame 0: K must have positive focal lengths"),
        ("partialK", "frame 1: 'K' is given for some frames but not all"),
        ("key", "frame 0: unknown key 'k'"),
        ("empty", "'frames' must be a non-empty list"),
        ("time", "frame 1: time 60 lies outside the clip [0, 48]"),
    ],
)
def test_validation_errors(tmp_path, kind, message):
    path = tmp_path / "trajectory.json"
    eye = np.eye(4)
    num_frames = 4
    if kind == "nan":
        bad = eye.copy()
        bad[0, 3] = float("nan")
        _write(path, [{"c2w": (bad if i == 2 else eye).tolist()} for i in range(4)])  # json writes NaN
    elif kind in ("scaled", "reflect", "lastrow"):
        bad = eye.copy()
        idx = {"scaled": 1, "reflect": 3, "lastrow": 0}[kind]
        if kind == "scaled":
            bad[:3, :3] *= 1.1
        elif kind == "reflect":
            bad[0, 0] = -1.0
        else:
            bad[3, 0] = 0.5
        _write(path, [{"c2w": (bad if i == idx else eye).tolist()} for i in range(4)])
    elif kind == "count":
        num_frames = 49
        _write(path)
    elif kind == "format":
        _write(path, format="something")
    elif kind == "version":
        _write(path, version=2)
    elif kind == "mode":
        _write(path, mode="sideways")
    elif kind == "notjson":
        path.write_text('{"format": "gsdit-trajectory", "frames": [')
    elif kind == "shape":
        _write(path, [{"c2w": eye.tolist() if i != 1 else np.eye(3).tolist()} for i in range(4)])
    elif kind == "badK":
        K = [[-500.0, 0, 320], [0, 500, 240], [0, 0, 1]]
        _write(path, [{"c2w": eye.tolist(), "K": K} for _ in range(4)])
    elif kind == "partialK":
        K = default_K(64, 48).tolist()
        _write(path, [{"c2w": eye.tolist(), **({"K": K} if i == 0 else {})} for i in range(4)])
    elif kind == "key":
        _write(path, [{"c2w": eye.tolist(), "k": 1} for _ in range(4)])
    elif kind == "empty":
        _write(path, [])
    elif kind == "time":
        num_frames = 49
        _write(path, [{"c2w": eye.tolist(), "time": [0.0, 60.0, 1.0, 2.0][i]} for i in range(4)])
    with pytest.raises(InputError) as e:
        load_trajectory(path, num_frames=num_frames)
    msg = str(e.value)
    assert message in msg and str(path) in msg and "\n" not in msg, msg


def test_validate_in_memory_and_save_refuses_invalid(tmp_path):
    bad = static(3)
    bad.c2w[1, :3, :3] *= 2.0
    with pytest.raises(InputError, match="trajectory 'static': frame 1: c2w is not a rigid"):
        validate_trajectory(bad)
    with pytest.raises(InputError):
        save_trajectory(bad, tmp_path / "t.json")
    assert not any(tmp_path.iterdir())
    with pytest.raises(InputError, match="trajectory 'static' has 3 frames, the clip has 5"):
        validate_trajectory(static(3), num_frames=5)
    # A tiny numerical error (JSON written with 6 decimals) is accepted.
    R = np.round(rotation_about_axis([1, 2, 3], 0.7), 6)
    T = np.eye(4)
    T[:3, :3] = R
    validate_trajectory(Trajectory(T[None]))


# ---------------------------------------------------------------- relative / global


def test_relative_global_round_trip():
    rng = np.random.default_rng(3)
    T = 8
    src = np.stack([random_pose(rng) for _ in range(T)])
    rel = _traj(rng, T=T, with_time=False)
    glob = rel.to_global(src)
    assert glob.mode == "global"
    np.testing.assert_allclose(glob.c2w, src @ rel.c2w, atol=1e-12)
    np.testing.assert_allclose(glob.camera_from_source(src), rel.c2w, atol=1e-12)
    back = glob.to_relative(src)
    assert back.mode == "relative"
    np.testing.assert_allclose(back.c2w, rel.c2w, atol=1e-12)
    np.testing.assert_array_equal(back.K, rel.K)
    # Meaning: points in new-camera coords = inv(P[t]) @ points in source-camera-t coords.
    X_world = rng.normal(size=(20, 3)) + [0, 0, 5]
    for t in range(T):
        X_src = transform_points(np.linalg.inv(src[t]), X_world)
        X_new = transform_points(np.linalg.inv(glob.c2w[t]), X_world)
        np.testing.assert_allclose(
            transform_points(np.linalg.inv(glob.camera_from_source(src)[t]), X_src), X_new, atol=1e-10
        )
    with pytest.raises(InputError, match=r"global trajectory needs a posed clip \(c2w\)"):
        glob.camera_from_source(None)
    # Re-timed frames are offsets from the source camera at their source time.
    timed = Trajectory(rel.c2w[:3], time=[5.0, 2.0, 7.0], name="timed")
    np.testing.assert_allclose(timed.to_global(src).c2w, src[[5, 2, 7]] @ rel.c2w[:3], atol=1e-12)


# ---------------------------------------------------------------- resample


def test_resample_hits_exact_samples():
    K = default_K(64, 48)
    np.testing.assert_allclose(orbit("left", 49, 40).resample(25).c2w, orbit("left", 25, 40).c2w, atol=1e-12)
    np.testing.assert_allclose(zoom(3, 49, K).resample(13).K, zoom(3, 13, K).K, rtol=1e-12)
    np.testing.assert_array_equal(static(1).resample(4).c2w, static(4).c2w)
    assert len(arcball("up", 49).resample(50)) == 50


# ---------------------------------------------------------------- SE(3)


def test_se3_helpers():
    rng = np.random.default_rng(4)
    for _ in range(5):
        axis, angle = rng.normal(size=3), rng.uniform(-3, 3)
        ref = Rotation.from_rotvec(axis / np.linalg.norm(axis) * angle).as_matrix()
        np.testing.assert_allclose(rotation_about_axis(axis, angle), ref, atol=1e-12)
    T = random_pose(rng)
    np.testing.assert_allclose(invert_se3(T) @ T, np.eye(4), atol=1e-12)
    pts = rng.normal(size=(7, 3))
    np.testing.assert_allclose(transform_points(T, pts), (np.c_[pts, np.ones(7)] @ T.T)[:, :3], atol=1e-12)
    assert is_rigid(T) and not is_rigid(T * 1.01) and not is_rigid(np.diag([1.0, 1.0, -1.0, 1.0]))
    np.testing.assert_allclose(look_at([0, 0, 0], [0, 0, 1]), np.eye(4), atol=1e-15)
    cam = look_at([1.0, -2.0, 0.5], [0.0, 0.0, 4.0])
    assert is_rigid(cam, tol=1e-12) and cam[1, 1] > 0  # camera y stays pointing down (+y)
    with pytest.raises(InputError, match="parallel"):
        look_at([0, 0, 0], [0, 1, 0])
    T1 = random_pose(rng)
    mid = interpolate_se3(T, T1, 0.5)
    np.testing.assert_allclose(mid[:3, 3], (T[:3, 3] + T1[:3, 3]) / 2)
    np.testing.assert_allclose(interpolate_se3(mid, T1, 1.0), T1)
    ang = Rotation.from_matrix(T[:3, :3].T @ T1[:3, :3]).magnitude()
    assert Rotation.from_matrix(T[:3, :3].T @ mid[:3, :3]).magnitude() == pytest.approx(ang / 2)


# ---------------------------------------------------------------- intrinsics


def test_K_from_fov_and_default():
    K = K_from_fov(640, 480, 90.0)
    np.testing.assert_allclose(K, [[320, 0, 320], [0, 320, 240], [0, 0, 1]], atol=1e-12)
    np.testing.assert_allclose(K_from_fov(640, 480, 90.0, axis="vertical")[0, 0], 240.0)
    np.testing.assert_allclose(K_from_fov(640, 480, 90.0, axis="diagonal")[0, 0], 400.0)
    Kd = default_K(640, 480)
    # 60° horizontal: the left and right image edges are at ±30° from the axis.
    assert math.degrees(2 * math.atan(320 / Kd[0, 0])) == pytest.approx(60.0)
    assert Kd[0, 0] == Kd[1, 1]
    with pytest.raises(InputError, match="field of view"):
        K_from_fov(640, 480, 180.0)
    with pytest.raises(InputError, match="image size"):
        K_from_fov(0, 480, 60.0)


def test_scale_and_crop_follow_the_pixels():
    K = np.array([[500.0, 0.0, 321.5], [0.0, 510.0, 239.0], [0.0, 0.0, 1.0]])
    X = np.array([[0.3, -0.2, 2.0], [-1.0, 0.5, 4.0]])
    uv = project(np.eye(4), K, X)
    np.testing.assert_allclose(project(np.eye(4), scale_K(K, 0.5, 0.25), X), uv * [0.5, 0.25], atol=1e-12)
    # Halving a 640-wide centred camera gives the centred 320-wide one.
    np.testing.assert_allclose(scale_K(K_from_fov(640, 480, 60), 0.5)[:2, 2], [160.0, 120.0])
    np.testing.assert_allclose(project(np.eye(4), crop_K(K, 10.0, 20.5), X), uv - [10.0, 20.5], atol=1e-12)
    assert K[0, 2] == 321.5  # inputs are not modified


def test_load_K_file_kinds(tmp_path):
    K = np.array([[585.0, 0.0, 320.0], [0.0, 586.0, 240.0], [0.0, 0.0, 1.0]])
    (tmp_path / "k.txt").write_text("585 0 320\n0 586 240\n0 0 1\n")
    (tmp_path / "k.json").write_text(json.dumps({"K": K.tolist()}))
    (tmp_path / "f.json").write_text(json.dumps({"fx": 585, "fy": 586, "cx": 320, "cy": 240}))
    np.save(tmp_path / "k.npy", K)
    np.savez(tmp_path / "k.npz", K=K)
    for name in ("k.txt", "k.json", "f.json", "k.npy", "k.npz"):
        np.testing.assert_array_equal(load_K(tmp_path / name, 640, 480), K)
    (tmp_path / "c.json").write_text(json.dumps({"fx": 100}))
    np.testing.assert_array_equal(
        load_K(tmp_path / "c.json", 64, 48), [[100, 0, 32], [0, 100, 24], [0, 0, 1]]
    )


@pytest.mark.parametrize(
    "name, content, message",
    [
        ("bad.txt", "1 2 3\n4 5 6\n", "must be a 3x3 matrix"),
        ("bad2.txt", "a b c\n", "cannot read intrinsics"),
        ("bad.json", "{", "is not valid JSON"),
        ("keys.json", '{"f": 3}', "has neither 'K' nor 'fx'"),
        ("neg.json", '{"K": [[-5, 0, 3], [0, 5, 3], [0, 0, 1]]}', "positive focal lengths"),
        ("nan.json", '{"K": [[NaN, 0, 3], [0, 5, 3], [0, 0, 1]]}', "non-finite"),
        ("far.json", '{"fx": 500, "cx": 960, "cy": 540}', "lies outside the 64x48 image"),
        ("none.npz", None, "has no array 'K'"),
        ("absent.txt", None, "not found"),
    ],
)
def test_load_K_errors(tmp_path, name, content, message):
    path = tmp_path / name
    if content is not None:
        path.write_text(content)
    elif name.endswith(".npz"):
        np.savez(path, Ks=np.eye(3))
    with pytest.raises(InputError) as e:
        load_K(path, 64, 48)
    assert message in str(e.value) and "\n" not in str(e.value), str(e.value)


def test_load_K_real_7scenes():
    path = DATA / "rgbd-7scenes" / "camera-intrinsics.txt"
    if not path.is_file():
        pytest.skip(f"real test data not found at {path}")
    np.testing.assert_allclose(load_K(path, 640, 480), [[585, 0, 320], [0, 585, 240], [0, 0, 1]])


def test_validate_K():
    with pytest.raises(InputError, match="3x3"):
        validate_K(np.eye(4))
    with pytest.raises(InputError, match=r"\[0,0,1\]"):
        validate_K([[5, 0, 1], [0, 5, 1], [0, 1, 1]])
    assert validate_K([[5, 0, 1], [0, 5, 1], [0, 0, 1]]).dtype == np.float64


# ---------------------------------------------------------------- preview


def test_preview_writes_png(tmp_path):
    K = default_K(256, 160)
    rng = np.random.default_rng(5)
    src = np.stack([np.eye(4)] * 9)
    src[:, 0, 3] = np.linspace(0, 0.5, 9)
    pts = rng.uniform([-1, -1, 1.5], [1, 1, 3], (200, 3))
    out = tmp_path / "sub" / "preview.png"
    preview_trajectory(
        [arcball("up-left", 9), dolly_zoom(0.5, 9, K, 2.0)],
        out,
        K=K,
        width=256,
        height=160,
        src_c2w=src,
        points=pts,
        point_colors=rng.uniform(0, 1, (200, 3)),
        subject_depth=2.0,
    )
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert sorted(p.name for p in out.parent.iterdir()) == ["preview.png"]
    with pytest.raises(InputError, match="must end in one of"):
        preview_trajectory(static(3), tmp_path / "x.unknown")
