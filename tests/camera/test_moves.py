"""Keyframed camera moves (gsdit.camera.moves): signs, units, composition order, keys, interpolation, JSON."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from gsdit.camera import (
    arcball,
    default_K,
    interpolate_se3,
    is_rigid,
    make_trajectory,
    orbit,
    rotation_about_axis,
    zoom,
)
from gsdit.camera.moves import CHANNELS, Keyframe, keyframed_trajectory, load_moves, move_pose, parse_moves
from gsdit.camera.se3 import rotation_angle
from gsdit.errors import InputError

W, H = 512, 320
K = default_K(W, H)
CX, CY = W / 2, H / 2
D0 = 2.5  # subject depth


def project(c2w: np.ndarray, Kt: np.ndarray, X) -> np.ndarray:  # X [N,3] source coords -> [N,2] pixels
    X = np.atleast_2d(np.asarray(X, dtype=np.float64))
    x = (X - c2w[:3, 3]) @ c2w[:3, :3]
    uv = x @ Kt.T
    return uv[:, :2] / uv[:, 2:3]


def last_view(spec: str, T: int = 9, d0: float = D0):
    tr = make_trajectory(spec, T, K, W, H, subject_depth=d0)
    return tr.c2w[-1], tr.intrinsics(K)[-1]


AHEAD = np.array([[0.0, 0.0, D0]])


# ---------------------------------------------------------------- signs: what the operator expects


@pytest.mark.parametrize(
    "move, du_sign, dv_sign",
    [
        ("pan-left:10", +1, 0),  # the camera turns left: what was ahead slides right in the image
        ("pan-right:10", -1, 0),
        ("tilt-up:10", 0, +1),  # looks up: the scene slides down
        ("tilt-down:10", 0, -1),
        ("truck-right:0.1", -1, 0),  # moves right: the scene slides left
        ("truck-left:0.1", +1, 0),
        ("pedestal-up:0.1", 0, +1),  # rises: the scene slides down
        ("pedestal-down:0.1", 0, -1),
    ],
)
def test_move_signs_point_ahead(move, du_sign, dv_sign):
    c2w, Kt = last_view(f"move:{move}")
    u, v = project(c2w, Kt, AHEAD)[0]
    for d, sign in ((u - CX, du_sign), (v - CY, dv_sign)):
        if sign == 0:
            assert abs(d) < 1e-9
        else:
            assert sign * d > 1.0, (move, u, v)


def test_move_sign_conventions_in_axes():
    # pan-left yaws the optical axis to −x, tilt-up to −y; truck-right = +x, pedestal-up = −y, dolly-in = +z.
    assert last_view("move:pan-left:10")[0][0, 2] < 0
    assert last_view("move:tilt-up:10")[0][1, 2] < 0
    assert last_view("move:truck-right:0.2")[0][:3, 3] == pytest.approx([0.2 * D0, 0, 0])
    assert last_view("move:pedestal-up:0.2")[0][:3, 3] == pytest.approx([0, -0.2 * D0, 0])
    assert last_view("move:dolly-in:0.2")[0][:3, 3] == pytest.approx([0, 0, 0.2 * D0])
    assert last_view("move:dolly:0.2")[0][:3, 3] == pytest.approx([0, 0, 0.2 * D0])
    assert last_view("move:dolly-out:0.2")[0][:3, 3] == pytest.approx([0, 0, -0.2 * D0])
    assert last_view("move:push-in:0.2")[0][:3, 3] == pytest.approx([0, 0, 0.2 * D0])
    assert last_view("move:pull-out:0.2")[0][:3, 3] == pytest.approx([0, 0, -0.2 * D0])


@pytest.mark.parametrize("move, grows", [("dolly-in:0.3", True), ("dolly-out:0.3", False), ("zoom:2", True)])
def test_dolly_and_zoom_scale_the_image(move, grows):
    c2w, Kt = last_view(f"move:{move}")
    off = np.array([[0.3, 0.2, D0]])
    r0 = np.linalg.norm(project(np.eye(4), K, off) - [CX, CY])
    r1 = np.linalg.norm(project(c2w, Kt, off) - [CX, CY])
    assert (r1 > 1.1 * r0) if grows else (r1 < 0.9 * r0)
    np.testing.assert_allclose(project(c2w, Kt, AHEAD)[0], [CX, CY], atol=1e-9)  # the centre stays
    if move == "zoom:2":
        assert r1 == pytest.approx(2 * r0)


@pytest.mark.parametrize("move, dv_sign", [("roll-right:10", -1), ("roll-left:10", +1)])
def test_roll_turns_the_image(move, dv_sign):
    # roll-right tips the camera's top to the right (clockwise from behind): the scene turns
    # counter-clockwise on screen, so a point right of the centre rises (v decreases).
    c2w, Kt = last_view(f"move:{move}")
    u, v = project(c2w, Kt, [[0.5, 0.0, D0]])[0]
    assert dv_sign * (v - CY) > 1.0 and u > CX
    up = c2w[:3, :3] @ [0.0, -1.0, 0.0]  # the camera's up vector in source coordinates
    assert (up[0] > 0) == (move == "roll-right:10")


@pytest.mark.parametrize("direction", ["left", "right", "up", "down", "up-left", "down-right"])
def test_orbit_keeps_the_subject_centred_and_matches_orbit_preset(direction):
    tr = make_trajectory(f"move:orbit-{direction}:30", 9, K, W, H, subject_depth=D0)
    for t in range(9):
        np.testing.assert_allclose(project(tr.c2w[t], K, AHEAD)[0], [CX, CY], atol=1e-9)
    # With the pivot of the orbit preset it is the same geometry.
    tr2 = make_trajectory(f"move:orbit-{direction}:30@2", 9, K, W, H, subject_depth=D0)
    np.testing.assert_allclose(tr2.c2w, orbit(direction, 9, 30.0).c2w, atol=1e-12)


def test_orbit_moves_towards_its_direction():
    c2w, _ = last_view("move:orbit-left:20")
    assert c2w[0, 3] < -0.1 and c2w[0, 2] > 0  # centre to the left, looking right at the subject
    far = project(c2w, K, [[0.0, 0.0, 10 * D0]])[0]
    near = project(c2w, K, [[0.0, 0.0, 0.5 * D0]])[0]
    assert far[0] < CX - 1 < CX + 1 < near[0]  # parallax: the background follows the camera, the front not


def test_zoom_move_equals_zoom_preset():
    tr = make_trajectory("move:zoom:2", 11, K, W, H)
    np.testing.assert_allclose(tr.K, zoom(2.0, 11, K).K, rtol=1e-15)
    np.testing.assert_array_equal(tr.c2w, np.tile(np.eye(4), (11, 1, 1)))
    assert make_trajectory("move:pan-left:10", 5, K, W, H).K is None  # no zoom: keep the source K


def test_distances_are_in_subject_units():
    # The same preset on a scene scaled by s (subject depth s·d0) gives the same picture.
    for s in (0.5, 1.0, 7.0):
        tr = make_trajectory("move:truck-right:0.2+dolly-in:0.3+pedestal-up:0.1", 5, K, W, H, subject_depth=s)
        np.testing.assert_allclose(tr.c2w[-1, :3, 3], s * np.array([0.2, -0.1, 0.3]), atol=1e-12)
        pts = s * np.array([[0.3, 0.1, 1.0], [-0.2, 0.4, 2.0]])
        unit = make_trajectory(
            "move:truck-right:0.2+dolly-in:0.3+pedestal-up:0.1", 5, K, W, H, subject_depth=1.0
        )
        ref = project(unit.c2w[-1], K, pts / s)
        np.testing.assert_allclose(project(tr.c2w[-1], K, pts), ref, atol=1e-9)
    # Rotations alone need no subject depth; translations do.
    make_trajectory("move:pan-left:10+tilt-up:5+zoom:1.2", 5, K, W, H)
    with pytest.raises(InputError, match="subject-distance units"):
        make_trajectory("move:dolly:0.2", 5, K, W, H)


# ---------------------------------------------------------------- composition order


def test_written_order_does_not_matter_channels_add():
    a = make_trajectory("move:pan-left:20+dolly:0.3+tilt-up:5", 7, K, W, H, subject_depth=D0)
    b = make_trajectory("move:tilt-up:5+dolly:0.3+pan-left:20", 7, K, W, H, subject_depth=D0)
    np.testing.assert_array_equal(a.c2w, b.c2w)
    c = make_trajectory("move:pan-left:10+pan-left:10+dolly:0.3", 7, K, W, H, subject_depth=D0)
    d = make_trajectory("move:pan-left:20+dolly:0.3", 7, K, W, H, subject_depth=D0)
    np.testing.assert_allclose(c.c2w, d.c2w, atol=1e-15)
    assert make_trajectory("move:zoom:2+zoom:1.5", 3, K, W, H).K[-1, 0, 0] == pytest.approx(3 * K[0, 0])


def test_fixed_rig_order():
    """c2w = O(orbit) · T(truck, pedestal, dolly) · R_y(pan) R_x(tilt) R_z(roll) · T(push ẑ)."""
    s = parse_moves(
        "orbit-left:20+truck-right:0.1+dolly:0.2+pan-right:30+tilt-up:10+roll-right:5+push-in:0.4"
    )
    got = move_pose(s, D0, 3.0)

    def T(v):
        m = np.eye(4)
        m[:3, 3] = v
        return m

    def R(axis, deg):
        m = np.eye(4)
        m[:3, :3] = rotation_about_axis(axis, math.radians(deg))
        return m

    p = np.array([0.0, 0.0, 3.0])
    orbit_m = T(p) @ R([0, 1, 0], 20) @ T(-p)  # orbit-left: rotation about d × ẑ = (0, 1, 0)
    expected = (
        orbit_m
        @ T(D0 * np.array([0.1, 0.0, 0.2]))
        @ R([0, 1, 0], 30)
        @ R([1, 0, 0], 10)
        @ R([0, 0, 1], 5)
        @ T([0.0, 0.0, 0.4 * D0])
    )
    np.testing.assert_allclose(got, expected, atol=1e-12)
    np.testing.assert_allclose(orbit_m, arcball("left", 3, 20.0, (0, 0, 3.0)).c2w[1], atol=1e-12)


def test_dolly_rides_the_rails_push_follows_the_view():
    dolly = last_view("move:pan-right:90+dolly-in:0.4")[0]
    push = last_view("move:pan-right:90+push-in:0.4")[0]
    np.testing.assert_allclose(dolly[:3, 3], [0, 0, 0.4 * D0], atol=1e-12)  # along the source axis
    np.testing.assert_allclose(push[:3, 3], [0.4 * D0, 0, 0], atol=1e-12)  # along the panned axis
    # Tilt is about the panned x axis: pan right 90° then tilt up 10° looks right and up.
    axis = last_view("move:tilt-up:10+pan-right:90")[0][:3, 2]
    np.testing.assert_allclose(axis, [math.cos(math.radians(10)), -math.sin(math.radians(10)), 0], atol=1e-12)


# ---------------------------------------------------------------- keyframes and interpolation

KEYS = "0=static,24=pan-left:20,48=pan-left:20+dolly:0.3"


@pytest.mark.parametrize("interp", ["spline", "linear", "slerp"])
def test_keyframes_are_hit_exactly(interp):
    tr = make_trajectory(f"move:{KEYS},{interp}", 49, K, W, H, subject_depth=D0)
    assert is_rigid(tr.c2w, tol=1e-12)
    np.testing.assert_array_equal(tr.c2w[0], np.eye(4))
    np.testing.assert_allclose(tr.c2w[24], move_pose(parse_moves("pan-left:20"), D0, D0), atol=1e-15)
    np.testing.assert_allclose(
        tr.c2w[48], move_pose(parse_moves("pan-left:20+dolly:0.3"), D0, D0), atol=1e-15
    )
    assert tr.c2w[48][:3, 3] == pytest.approx([0, 0, 0.3 * D0])


def test_spline_holds_without_overshoot():
    tr = make_trajectory(f"move:{KEYS}", 49, K, W, H, subject_depth=D0)
    pan = np.degrees(rotation_angle(tr.c2w[:, :3, :3]))
    np.testing.assert_allclose(pan[24:], 20.0, atol=1e-9)  # the pan holds at 20° from frame 24 on
    assert np.all(np.diff(pan[:25]) >= -1e-12) and pan.max() <= 20.0 + 1e-9
    z = tr.c2w[:, 2, 3]
    np.testing.assert_allclose(z[:25], 0.0, atol=1e-15)
    assert np.all(np.diff(z[24:]) >= 0)


def test_spline_velocity_is_continuous_linear_is_not():
    keys = "0=static,20=pan-left:20,48=pan-left:40+truck-right:0.5"
    T = 49
    vel = {}
    for interp in ("spline", "linear"):
        tr = make_trajectory(f"move:{keys},{interp}", T, K, W, H, subject_depth=D0)
        pan = np.degrees(rotation_angle(tr.c2w[:, :3, :3]))
        vel[interp] = (np.diff(pan), np.diff(tr.c2w[:, 0, 3]))
    for v in vel["spline"]:
        assert np.abs(np.diff(v)).max() < 0.12 * np.abs(v).max()  # no jump: small changes per frame
    jump = np.abs(np.diff(vel["linear"][0])).max()
    assert jump == pytest.approx(1.0 - 20.0 / 28.0, abs=1e-9)  # 1°/frame, then 20° in 28 frames


def test_spline_is_c1_on_a_fine_grid():
    # Velocity just before and after an inner key agree as the grid gets finer (no kink).
    for scale in (1, 10):
        T = 48 * scale + 1
        keys = [
            Keyframe(0, tuple(parse_moves("static"))),
            Keyframe(12 * scale, tuple(parse_moves("pan-left:10+dolly:0.1"))),
            Keyframe(48 * scale, tuple(parse_moves("pan-left:40+dolly:0.5"))),
        ]
        tr = keyframed_trajectory(keys, T, K, D0)
        z = tr.c2w[:, 2, 3]
        k = 12 * scale
        left, right = (z[k] - z[k - 1]) * scale, (z[k + 1] - z[k]) * scale  # per original frame
        assert abs(right - left) < 0.02 * D0 / scale


def test_slerp_is_geodesic_between_keys():
    spec = "move:0=static,40=pan-right:30+tilt-up:20+truck-left:0.2,slerp"
    tr = make_trajectory(spec, 41, K, W, H, subject_depth=D0)
    end = tr.c2w[40]
    for t in (10, 20, 33):
        np.testing.assert_allclose(tr.c2w[t], interpolate_se3(np.eye(4), end, t / 40), atol=1e-12)


def test_keys_end_percent_and_holds_outside():
    tr = make_trajectory("move:10=static,50%=pan-left:10,end=pan-left:30", 41, K, W, H)
    pan = np.degrees(rotation_angle(tr.c2w[:, :3, :3]))
    np.testing.assert_allclose(pan[:11], 0.0, atol=1e-12)  # before the first key: its state
    assert pan[20] == pytest.approx(10.0, abs=1e-12) and pan[40] == pytest.approx(30.0, abs=1e-12)
    one = make_trajectory("move:5=pan-left:10", 9, K, W, H)  # a single key holds everywhere
    np.testing.assert_allclose(np.degrees(rotation_angle(one.c2w[:, :3, :3])), 10.0, atol=1e-12)
    assert make_trajectory("move:pan-left:10", 1, K, W, H).c2w.shape == (1, 4, 4)


def test_simple_form_is_a_ramp_from_static():
    a = make_trajectory("move:pan-left:20+dolly:0.3", 13, K, W, H, subject_depth=D0)
    b = make_trajectory("move:0=static,end=pan-left:20+dolly:0.3", 13, K, W, H, subject_depth=D0)
    np.testing.assert_array_equal(a.c2w, b.c2w)
    # two keys: the spline is the straight ramp (constant speed), like the other presets
    np.testing.assert_allclose(a.c2w[:, 2, 3], 0.3 * D0 * np.arange(13) / 12, atol=1e-12)
    assert a.name == "move-pan-left20_dolly0.3" and a.mode == "relative"


# ---------------------------------------------------------------- JSON


def _moves_file(path, **doc):
    base = {"format": "gsdit-moves", "version": 1}
    base.update(doc)
    path.write_text(json.dumps(base))
    return path


def test_moves_json_equals_string(tmp_path):
    path = _moves_file(
        tmp_path / "reveal.json",
        interpolation="spline",
        keyframes=[
            {"frame": 0, "moves": []},
            {"frame": 24, "moves": ["pan-left:20"]},
            {"frame": "end", "moves": ["pan-left:20", {"move": "dolly", "amount": 0.3}]},
        ],
    )
    tr = make_trajectory(str(path), 49, K, W, H, subject_depth=D0)
    ref = make_trajectory(f"move:{KEYS}", 49, K, W, H, subject_depth=D0)
    np.testing.assert_array_equal(tr.c2w, ref.c2w)
    assert tr.name == "reveal" and tr.time is None
    direct = load_moves(path, 49, K, D0)
    np.testing.assert_array_equal(direct.c2w, ref.c2w)


def test_moves_json_pivot_and_retime(tmp_path):
    path = _moves_file(
        tmp_path / "bullet.json",
        pivot=6,
        retime="freeze:4",
        keyframes=[{"frame": 0, "moves": ["static"]}, {"frame": "end", "moves": ["orbit-left:30"]}],
    )
    tr = make_trajectory(str(path), 9, K, W, H)  # orbit about an explicit pivot: no subject depth needed
    np.testing.assert_array_equal(tr.time, np.full(9, 4.0))
    for t in range(9):
        np.testing.assert_allclose(project(tr.c2w[t], K, [[0, 0, 6.0]])[0], [CX, CY], atol=1e-9)
    slow = make_trajectory(f"{path}|slow:2", 9, K, W, H)
    assert len(slow) == 17 and np.all(slow.time == 4.0) and slow.name == "bullet-freeze-4-slow-2"


def test_state_channels_are_documented():
    assert CHANNELS[0] == "pan" and CHANNELS[-1] == "zoom"
    s = parse_moves("static")
    assert s.tolist() == [0.0] * (len(CHANNELS) - 1) + [1.0]
