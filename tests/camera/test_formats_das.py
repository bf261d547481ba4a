"""Diffusion as Shader motion strings: gsdit's relative cameras against a transcription of DaS's
CameraMotionGenerator.get_default_motion and its projection (w2s_moge)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gsdit.camera.formats import ImportContext, detect_format, formats, read_cameras
from gsdit.camera.formats.das import parse_das
from gsdit.camera.trajectory import validate_trajectory
from gsdit.errors import InputError

F = (720 / 2) / math.tan(math.radians(55) / 2)
K = np.array([[F, 0, 360], [0, F, 240], [0, 0, 1]])  # DaS's default K (FOV 55° at 720×480)


# --- DaS's code, transcribed (models/pipelines.py) ------------------------------------------------------


def their_rot(angle, axis):
    c, s = math.cos(math.radians(angle)), math.sin(math.radians(angle))
    return {
        "x": np.array([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1]]),
        "y": np.array([[c, 0, s, 0], [0, 1, 0, 0], [-s, 0, c, 0], [0, 0, 0, 1]]),
        "z": np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]),
    }[axis].astype(float)


def their_spiral(radius, n=49):
    t = np.linspace(0, 1, n)
    r = np.sin(np.pi * t) * radius * 0.1
    theta = 2 * np.pi * t
    y, x, z = r * np.cos(theta) * 0.3, r * np.sin(theta), -r
    z[z < 0] *= 0.5
    z[z > 0] *= 0.5
    target = np.array([0, 0, radius * 0.5])
    out = []
    for pos in np.vstack([x, y, z]).T:
        d = (target - pos) / np.linalg.norm(target - pos)
        right = np.cross(np.array([0, 1, 0]), d)
        right /= np.linalg.norm(right)
        up = np.cross(d, right)
        m = np.eye(4)
        m[:3, :3] = np.linalg.inv(np.vstack([right, up, d]))
        m[:3, 3] = pos
        out.append(m)
    return np.stack(out)


def their_motion(text):
    final = np.tile(np.eye(4), (49, 1, 1))
    for transform in [s.strip() for s in text.split(";")]:
        p = transform.lower().split()
        if not p:
            continue
        s, e = 0, 48
        n_range = {"trans": 6, "rot": 5, "spiral": 4}[p[0]]
        if len(p) == n_range:
            s, e = max(0, min(48, int(p[-2]))), max(0, min(48, int(p[-1])))
            if s > e:
                s, e = e, s
        cur = np.tile(np.eye(4), (49, 1, 1))
        table = their_spiral(float(p[1])) if p[0] == "spiral" else None
        for f in range(49):
            if f < s:
                continue
            if f <= e:
                t = (f - s) / (e - s)
                if p[0] == "trans":
                    cur[f, :3, 3] = np.array([float(v) for v in p[1:4]]) * t
                elif p[0] == "rot":
                    cur[f] = their_rot(float(p[2]) * t, p[1])
                else:
                    cur[f] = table[int(t * (len(table) - 1))]
            else:
                cur[f] = cur[e]
        final = final @ cur
    return final


def their_project(poses, pts):  # w2s_moge: points of the first frame seen through poses [T,4,4]
    cam = np.einsum("tij,nj->tni", poses[:, :3, :3], pts) + poses[:, None, :3, 3]
    uv = cam @ K.T
    return uv[..., :2] / uv[..., 2:3]


def our_project(traj, pts):
    cam = np.einsum("tji,tnj->tni", traj.c2w[:, :3, :3], pts[None] - traj.c2w[:, None, :3, 3])
    uv = cam @ K.T
    return uv[..., :2] / uv[..., 2:3]


MOTIONS = [
    "trans 0 0 -0.5 0 30; rot x -25 0 30; trans -0.1 0 0 30 48",
    "rot y 25",
    "rot z 15 40 10; trans 0.2 -0.1 0.3 5 45",
    "spiral 2",
    "Spiral 1.5 10 40; ROT y -20 20 48",
    "trans 0.1 0 0 -5 100",  # clamped to 0..48
]


@pytest.mark.parametrize("motion", MOTIONS)
def test_matches_their_motion_and_projection(motion):
    traj = parse_das(motion)
    assert traj.mode == "relative" and len(traj) == 49 and traj.K is None
    validate_trajectory(traj, num_frames=49)
    M = their_motion(motion)
    np.testing.assert_allclose(np.linalg.inv(traj.c2w), M, atol=1e-9)
    rng = np.random.default_rng(1)
    pts = np.column_stack([rng.uniform(-1, 1, 30), rng.uniform(-0.7, 0.7, 30), rng.uniform(2, 6, 30)])
    np.testing.assert_allclose(our_project(traj, pts), their_project(M, pts), atol=1e-6)


def test_directions_as_their_code_moves_the_camera():
    c = {
        m: parse_das(m).c2w[-1] for m in ("trans 1 0 0", "trans 0 1 0", "trans 0 0 1", "rot x 20", "rot y 20")
    }
    assert c["trans 1 0 0"][0, 3] < 0  # + x: the camera moves left
    assert c["trans 0 1 0"][1, 3] < 0  # + y: up (the points move down)
    assert c["trans 0 0 1"][2, 3] < 0  # + z: back (zoom out)
    assert c["rot x 20"][1, 2] > 0  # + x: pitch down
    assert c["rot y 20"][0, 2] < 0  # + y: yaw left


def test_file_and_clip_length(tmp_path):
    (tmp_path / "motion.txt").write_text("trans 0 0 -0.5 0 30\nrot x -25 0 30;\n")
    assert detect_format(tmp_path / "motion.txt").name == "das"
    (traj,) = read_cameras(tmp_path / "motion.txt")
    np.testing.assert_allclose(
        np.linalg.inv(traj.c2w), their_motion("trans 0 0 -0.5 0 30; rot x -25 0 30"), atol=1e-9
    )
    (short,) = read_cameras(tmp_path / "motion.txt", ctx=ImportContext(num_frames=31))
    assert len(short) == 31
    np.testing.assert_allclose(short.c2w[30], traj.c2w[30], atol=1e-12)  # frame numbers are the clip's
    np.testing.assert_allclose(short.c2w[30:], np.repeat(traj.c2w[30:31], 1, axis=0), atol=1e-12)


def test_known_point_stays_put_under_pure_rotation_about_it():
    """A point on the optical axis stays at the principal point in every frame of a roll (rot z)."""
    traj = parse_das("rot z 40")
    X = np.array([[0.0, 0.0, 3.0]])
    np.testing.assert_allclose(our_project(traj, X)[:, 0], np.tile([360.0, 240.0], (49, 1)), atol=1e-6)


@pytest.mark.parametrize(
    ("motion", "match"),
    [
        ("trans 0 0", "expected 'trans dx dy dz"),
        ("rot w 10", "axis must be x, y or z"),
        ("rot y ten", "expected a number"),
        ("rot y nan", "values must be finite"),
        ("trans 0 0 1 5.5 10", "integer frame numbers"),
        ("trans 0 0 1 10 10", "start and end frame must differ"),
        ("zoom 2", "unknown operation 'zoom'"),
        ("spiral 0", "spiral radius must be non-zero"),
        (" ; ", "no operations"),
    ],
)
def test_malformed(tmp_path, motion, match):
    with pytest.raises(InputError, match=match) as e:
        parse_das(motion)
    assert "\n" not in str(e.value)
    (tmp_path / "m.txt").write_text(motion)
    with pytest.raises(InputError, match=match) as e:
        read_cameras(tmp_path / "m.txt", "das")
    assert str(tmp_path / "m.txt") in str(e.value)


def test_detection(tmp_path):
    detect = formats()["das"].detect
    for name, text in [
        ("a.txt", "0 1\n0 1\n0 1\n"),
        ("b.txt", "https://youtu.be/x\n0 1 2\n"),
        ("c.json", "rot y 3"),
    ]:
        (tmp_path / name).write_text(text)
        assert not detect(tmp_path / name, text)
    (tmp_path / "d.txt").write_text("trans 0 0 1; rot y 3\nspiral 2")
    assert detect(tmp_path / "d.txt", "trans 0 0 1; rot y 3\nspiral 2")
