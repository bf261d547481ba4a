"""ReCamMaster camera_extrinsics.json: a known path written as Unreal row-vector matrices in centimetres, and
the relative poses of ReCamMaster's own loader (transcribed here) reproduced."""

from __future__ import annotations

import json

import numpy as np
import pytest

from gsdit.camera.formats import ImportContext, anchor_to_first, detect_format, read_cameras
from gsdit.camera.se3 import look_at
from gsdit.camera.trajectory import validate_trajectory
from gsdit.errors import InputError

K = np.array([[400.0, 0.0, 416.0], [0.0, 400.0, 240.0], [0.0, 0.0, 1.0]])
SUBJECT = np.array([3.0, 1.0, 1.5])  # metres, gsdit world (x forward, y left, z up)
FLIP = np.diag([1.0, -1.0, 1.0])  # gsdit world <-> Unreal world (X forward, Y right, Z up)


def known_path(n=24, phase=0.0):
    """OpenCV c2w looking at SUBJECT from an arc that rises and closes in (gsdit's right-handed world)."""
    out = []
    for t in range(n):
        a = phase + 0.04 * t
        d = 4.0 - 0.03 * t
        eye = SUBJECT + [-d * np.cos(a), -d * np.sin(a), 0.3 + 0.02 * t]
        out.append(look_at(eye, SUBJECT, up=(0.0, 0.0, -1.0)))  # image up = world +z
    return np.stack(out)


def ue_value(c2w, fmt=repr):
    """One Unreal FMatrix as ReCamMaster stores it: rows = forward, right, up axes, then location (cm)."""
    x, y, z, p = c2w[:3, 0], c2w[:3, 1], c2w[:3, 2], c2w[:3, 3]
    rows = [FLIP @ z, FLIP @ x, FLIP @ -y]
    loc = FLIP @ p * 100.0
    text = "".join("[" + " ".join(fmt(float(v)) for v in r) + " 0] " for r in rows)
    return text + "[" + " ".join(fmt(float(v)) for v in loc) + " 1] "


def write_file(path, paths, fmt=repr):
    n = len(next(iter(paths.values())))
    data = {f"frame{t}": {cam: ue_value(c2w[t], fmt) for cam, c2w in paths.items()} for t in range(n)}
    path.write_text(json.dumps(data, indent=4))


def their_loader(
    value,
):  # inference_recammaster.py: parse_matrix, transpose, [1,2,0,3], negate column 1, /100
    rows = value.strip().split("] [")
    m = np.array([list(map(float, r.replace("[", "").replace("]", "").split())) for r in rows]).T
    c2w = m[:, [1, 2, 0, 3]]
    c2w[:3, 1] *= -1.0
    c2w[:3, 3] /= 100
    return c2w


@pytest.fixture
def cams(tmp_path):
    paths = {f"cam{i:02d}": known_path(phase=0.1 * i) for i in range(1, 4)}
    write_file(tmp_path / "camera_extrinsics.json", paths)
    return tmp_path / "camera_extrinsics.json", paths


def test_known_path_round_trip(cams):
    path, paths = cams
    assert detect_format(path).name == "recammaster"
    trajs = read_cameras(path)
    assert [t.name for t in trajs] == ["cam01", "cam02", "cam03"]
    for traj in trajs:
        assert traj.mode == "global" and len(traj) == 24 and traj.K is None
        validate_trajectory(traj)
        np.testing.assert_allclose(traj.c2w, paths[traj.name], atol=1e-6)
        X = (SUBJECT - traj.c2w[:, :3, 3])[:, None, :] @ traj.c2w[:, :3, :3]  # [T,1,3] camera coordinates
        px = (X[:, 0] @ K.T)[:, :2] / (X[:, 0] @ K.T)[:, 2:]
        np.testing.assert_allclose(px, np.tile([416.0, 240.0], (24, 1)), atol=1e-6)


def test_relative_poses_match_their_loader(cams):
    path, _ = cams
    data = json.loads(path.read_text())
    (traj,) = read_cameras(path, ctx=ImportContext(camera="cam02"))
    rel = anchor_to_first(traj)
    c0 = their_loader(data["frame0"]["cam02"])
    for t in range(24):
        theirs = np.linalg.inv(c0) @ their_loader(data[f"frame{t}"]["cam02"])
        np.testing.assert_allclose(rel.c2w[t], theirs, atol=1e-9)
    assert np.linalg.det(c0[:3, :3]) < 0  # their absolute poses live in Unreal's left-handed world


def test_their_every_fourth_frame_is_num_frames_21(tmp_path):
    paths = {"cam01": known_path(81)}
    write_file(tmp_path / "c.json", paths)
    (full,) = read_cameras(tmp_path / "c.json")
    (sub,) = read_cameras(tmp_path / "c.json", ctx=ImportContext(num_frames=21))
    assert len(full) == 81 and len(sub) == 21
    np.testing.assert_allclose(sub.c2w, full.c2w[::4], atol=1e-12)


def test_six_digit_values_as_in_their_file(tmp_path):
    write_file(tmp_path / "c.json", {"cam01": known_path()}, fmt=lambda v: f"{v:g}")
    (traj,) = read_cameras(tmp_path / "c.json")
    np.testing.assert_allclose(traj.c2w, known_path(), atol=1e-4)


def test_camera_choice(cams):
    path, paths = cams
    (t3,) = read_cameras(path, ctx=ImportContext(camera="3"))
    assert t3.name == "cam03"
    (t3,) = read_cameras(path, ctx=ImportContext(camera="cam03"))
    np.testing.assert_allclose(t3.c2w, paths["cam03"], atol=1e-6)
    with pytest.raises(InputError, match="no camera 'cam07'; it holds cam01, cam02, cam03"):
        read_cameras(path, ctx=ImportContext(camera="cam07"))


def test_directions_of_a_pan_right(tmp_path):
    """A camera turning to its right about Unreal's up axis (yaw +) looks towards +x in gsdit's frame."""
    frames = {}
    for t, yaw in enumerate(np.radians([0.0, 10.0, 20.0])):
        fwd, right = [np.cos(yaw), np.sin(yaw), 0.0], [-np.sin(yaw), np.cos(yaw), 0.0]
        value = (
            " ".join("[" + " ".join(map(str, r)) + " 0]" for r in (fwd, right, [0, 0, 1])) + " [100 0 50 1] "
        )
        frames[f"frame{t}"] = {"cam01": value}
    (tmp_path / "c.json").write_text(json.dumps(frames))
    rel = anchor_to_first(read_cameras(tmp_path / "c.json")[0])
    assert rel.c2w[-1, 0, 2] > 0.3  # optical axis turned right
    np.testing.assert_allclose(rel.c2w[:, :3, 3], 0.0, atol=1e-12)


@pytest.mark.parametrize(
    ("mutate", "match"),
    [
        (
            lambda d: d["frame1"].update(cam01="[1 0 0 0] [0 1 0 0] [0 0 1 0]"),
            r"frame1\.cam01: expected 4 bracketed",
        ),
        (
            lambda d: d["frame1"].update(cam01="[1 0 0 0] [0 1 0 0] [0 0 1 0] [nan 0 0 1]"),
            r"frame1\.cam01: .*finite",
        ),
        (
            lambda d: d["frame2"].update(cam01="[2 0 0 0] [0 1 0 0] [0 0 1 0] [0 0 0 1]"),
            r"frame2\.cam01: .*not a rotation",
        ),
        (lambda d: d["frame2"].update(cam01="[1 0 0 0] [0 1 0 0] [0 0 1 0] [0 0 0 1] [1]"), "frame2.cam01"),
        (lambda d: d["frame2"].update(cam01=[1, 0]), r"frame2\.cam01 must be a string"),
        (lambda d: d.pop("frame1"), "frame1 is missing"),
        (lambda d: d["frame2"].pop("cam02"), "frame2 has no cam02"),
        (lambda d: d.update(extra={}), "unexpected key 'extra'"),
    ],
)
def test_malformed(cams, mutate, match):
    path, _ = cams
    data = json.loads(path.read_text())
    mutate(data)
    path.write_text(json.dumps(data))
    with pytest.raises(InputError, match=match) as e:
        read_cameras(path, "recammaster")
    assert str(path) in str(e.value) and "\n" not in str(e.value)


def test_not_json(tmp_path):
    (tmp_path / "c.json").write_text('{"frame0": {"cam01": "[1 0 0 0]"')
    with pytest.raises(InputError, match="not valid JSON"):
        read_cameras(tmp_path / "c.json", "recammaster")
