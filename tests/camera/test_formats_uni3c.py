"""Uni3C cam_info.json: a file written as Uni3C's cam_render.py writes it reads back as the known path, K is
rescaled to the clip as src/dataset.py does, malformed files give one line."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from gsdit.camera import look_at, rotation_about_axis
from gsdit.camera.formats import ImportContext, detect_format, read_cameras
from gsdit.errors import InputError

W, H, T = 672, 384, 25
P = np.array([0.3, -0.2, 4.0])


def known_path() -> tuple[np.ndarray, np.ndarray]:  # [T,4,4] OpenCV c2w, [3,3] K (Uni3C stores one)
    c2w = []
    for t in range(T):
        a = t / (T - 1)
        eye = P + np.array([2.5 * math.sin(1.2 * a - 0.6), -0.4 - 0.6 * a, -3.5 + a])
        M = look_at(eye, P)
        M[:3, :3] = M[:3, :3] @ rotation_about_axis([0, 0, 1], 0.3 * a)
        c2w.append(M)
    return np.array(c2w), np.array([[512.0, 0, W / 2], [0, 512.0, H / 2], [0, 0, 1]])


def project(c2w: np.ndarray, K: np.ndarray, X: np.ndarray) -> np.ndarray:  # [T,2]
    Xc = np.einsum("tji,tj->ti", c2w[:, :3, :3], X[None] - c2w[:, :3, 3])
    uv = np.einsum("tij,tj->ti", K, Xc)
    return uv[:, :2] / uv[:, 2:]


def cam_info(c2w, K) -> dict:
    """As cam_render.py: {"intrinsic": K, "extrinsic": w2cs (OpenCV), "height", "width"}."""
    return {"intrinsic": K.tolist(), "extrinsic": np.linalg.inv(c2w).tolist(), "height": H, "width": W}


def write(tmp_path, data):
    f = tmp_path / "cam_info.json"
    f.write_text(json.dumps(data, indent=2))
    return f


def test_reads_cam_render_output(tmp_path):
    c2w, K = known_path()
    f = write(tmp_path, cam_info(c2w, K))
    assert detect_format(f).name == "uni3c"
    (traj,) = read_cameras(f)
    assert traj.mode == "global" and traj.time is None and len(traj) == T
    np.testing.assert_allclose(traj.c2w, c2w, atol=1e-9)
    np.testing.assert_allclose(traj.K, np.repeat(K[None], T, 0), atol=1e-9)
    np.testing.assert_allclose(project(traj.c2w, traj.K, P), np.tile([W / 2, H / 2], (T, 1)), atol=1e-6)


def test_K_rescaled_to_the_clip_and_per_frame_zoom(tmp_path):
    c2w, K = known_path()
    Ks = np.repeat(K[None], T, 0)
    Ks[:, :2, :2] *= np.linspace(1, 1.6, T)[:, None, None]
    data = cam_info(c2w, K)
    data["intrinsic"] = Ks.tolist()
    (traj,) = read_cameras(write(tmp_path, data), ctx=ImportContext(width=W // 2, height=H))
    np.testing.assert_allclose(traj.K[:, 0], Ks[:, 0] / 2, atol=1e-9)
    np.testing.assert_allclose(traj.K[:, 1], Ks[:, 1], atol=1e-9)


def _edit(edit):
    c2w, K = known_path()
    data = cam_info(c2w, K)
    edit(data)
    return data


MALFORMED = {
    "non_rigid": (
        _edit(lambda d: d["extrinsic"][6][0].__setitem__(0, 2.0)),
        r"extrinsic\[6\] is not a rigid",
    ),
    "nan": (
        _edit(lambda d: d["extrinsic"][2][1].__setitem__(3, float("nan"))),
        r"extrinsic\[2\] has non-finite",
    ),
    "three_rows": (_edit(lambda d: d["extrinsic"][4].pop()), r"extrinsic\[4\] must be a 4x4"),
    "missing_height": (_edit(lambda d: d.pop("height")), r"missing 'height'"),
    "intrinsic_shape": (_edit(lambda d: d["intrinsic"].pop()), r"intrinsic must be a 3x3"),
    "negative_focal": (
        _edit(lambda d: d["intrinsic"][0].__setitem__(0, -5.0)),
        r"intrinsic must have positive",
    ),
    "no_extrinsics": (_edit(lambda d: d.__setitem__("extrinsic", [])), r"'extrinsic' must be a non-empty"),
}


@pytest.mark.parametrize("case", sorted(MALFORMED))
def test_malformed_one_line(tmp_path, case):
    data, match = MALFORMED[case]
    f = write(tmp_path, data)
    with pytest.raises(InputError, match=match) as e:
        read_cameras(f, "uni3c")
    assert str(f) in str(e.value) and "\n" not in str(e.value)
