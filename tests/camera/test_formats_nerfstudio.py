"""nerfstudio transforms.json (and Stable Virtual Camera's) and the viewer's camera_path.json: files written
as those tools write them read back as the known path; gsdit's writers round-trip; malformed files give one
line."""

from __future__ import annotations

import copy
import json
import math

import numpy as np
import pytest

from gsdit.camera import look_at, rotation_about_axis
from gsdit.camera.formats import (
    ExportContext,
    ImportContext,
    detect_format,
    formats,
    read_cameras,
    write_cameras,
)
from gsdit.camera.trajectory import Trajectory, save_trajectory
from gsdit.errors import InputError

W, H, T = 640, 360, 24
P = np.array([0.3, -0.2, 4.0])
GL = np.diag([1.0, -1.0, -1.0, 1.0])
# COLMAP -> nerfstudio world, as ns-process-data records it (process_data/colmap_utils.py)
APPLIED = np.array([[1.0, 0, 0, 0], [0, 0, 1, 0], [0, -1, 0, 0]])


def known_path(square: bool = False) -> tuple[np.ndarray, np.ndarray]:  # [T,4,4] OpenCV c2w, [T,3,3] K
    """An arc around P with a roll about the optical axis and a zoom: P projects to (cx, cy) always."""
    c2w, K = [], []
    for t in range(T):
        a = t / (T - 1)
        eye = P + np.array([2.5 * math.sin(1.2 * a - 0.6), -0.4 - 0.6 * a, -3.5 + a])
        M = look_at(eye, P)
        M[:3, :3] = M[:3, :3] @ rotation_about_axis([0, 0, 1], 0.3 * a)
        f = 400.0 + 300.0 * a
        c2w.append(M)
        if square:
            K.append([[f, 0, W / 2], [0, f, H / 2], [0, 0, 1]])
        else:
            K.append([[f, 0, W / 2 + 7], [0, 1.02 * f, H / 2 - 5], [0, 0, 1]])
    return np.array(c2w), np.array(K)


def project(c2w: np.ndarray, K: np.ndarray, X: np.ndarray) -> np.ndarray:  # [T,2]
    Xc = np.einsum("tji,tj->ti", c2w[:, :3, :3], X[None] - c2w[:, :3, 3])
    uv = np.einsum("tij,tj->ti", K, Xc)
    return uv[:, :2] / uv[:, 2:]


def seva_transforms(c2w, K) -> dict:
    """As SEVA's create_transforms_simple (seva/eval.py): OpenCV→OpenGL by c2w·diag(1,-1,-1,1)."""
    frames = []
    for t in range(len(c2w)):
        frames.append(
            {
                "fl_x": K[t, 0, 0],
                "fl_y": K[t, 1, 1],
                "cx": K[t, 0, 2],
                "cy": K[t, 1, 2],
                "w": W,
                "h": H,
                "file_path": f"./{t:03d}.png",
                "transform_matrix": (c2w[t] @ GL).tolist(),
            }
        )
    return {"orientation_override": "none", "frames": frames}


def viewer_camera_path(c2w, K) -> dict:
    """As nerfstudio's viewer writes it (render_panel.py): keyframes first, then the per-frame camera_path."""
    fov = [math.degrees(2 * math.atan(H / 2 / K[t, 1, 1])) for t in range(len(c2w))]
    mats = [(c2w[t] @ GL).reshape(-1).tolist() for t in range(len(c2w))]
    keyframes = [
        {"matrix": m, "fov": v, "aspect": W / H, "override_transition_enabled": False}
        for m, v in zip(mats, fov, strict=True)
    ]
    return {
        "default_fov": fov[0],
        "default_transition_sec": 2.0,
        "keyframes": keyframes * 3,
        "camera_type": "perspective",
        "render_height": H,
        "render_width": W,
        "fps": 24,
        "seconds": len(c2w) / 24,
        "is_cycle": False,
        "smoothness_value": 0.5,
        "camera_path": [
            {"camera_to_world": m, "fov": v, "aspect": W / H} for m, v in zip(mats, fov, strict=True)
        ],
    }


def check_known(traj, c2w, K, atol=1e-6):
    np.testing.assert_allclose(traj.c2w, c2w, atol=atol)
    np.testing.assert_allclose(traj.K, K, atol=atol)
    np.testing.assert_allclose(project(traj.c2w, traj.K, P), K[:, :2, 2], atol=1e-5)


# -------------------------------------------------------------------------------------- transforms.json
def test_reads_seva_transforms(tmp_path):
    c2w, K = known_path()
    f = tmp_path / "transforms.json"
    f.write_text(json.dumps(seva_transforms(c2w, K), indent=5))
    assert detect_format(f).name == "nerfstudio"
    (traj,) = read_cameras(f)
    assert traj.mode == "global" and traj.time is None
    check_known(traj, c2w, K)


def test_reads_ns_process_data_layout_and_undoes_applied_transform(tmp_path):
    """Top-level intrinsics, saved = applied_transform · original (COLMAP world), as ns-process-data does."""
    c2w, K = known_path()
    K[:] = K[0]
    A = np.vstack([APPLIED, [0, 0, 0, 1]])
    data = {"w": W, "h": H, "fl_x": K[0, 0, 0], "fl_y": K[0, 1, 1], "cx": K[0, 0, 2], "cy": K[0, 1, 2]}
    data["camera_model"] = "OPENCV"
    saved = A @ c2w @ GL
    saved[:, :3, 3] *= 2.5  # applied_scale: nerfstudio's transform_poses_to_original_space divides it out
    data["frames"] = [
        {"file_path": f"images/frame_{t + 1:05d}.png", "transform_matrix": saved[t].tolist()}
        for t in range(T)
    ]
    data["applied_transform"] = APPLIED.tolist()
    data["applied_scale"] = 2.5
    f = tmp_path / "transforms.json"
    f.write_text(json.dumps(data, indent=4))
    (traj,) = read_cameras(f)
    check_known(traj, c2w, K)
    (half,) = read_cameras(f, ctx=ImportContext(width=W // 2, height=H // 2))
    np.testing.assert_allclose(half.K[:, :2], K[:, :2] / 2, atol=1e-9)


@pytest.mark.parametrize("mode", ["global", "relative"])
def test_transforms_round_trip(tmp_path, mode):
    c2w, K = known_path()
    time = np.linspace(0, 11.5, T) if mode == "relative" else None
    traj = Trajectory(c2w, K, time, mode, "arc")
    f = write_cameras(traj, tmp_path / "transforms.json", "nerfstudio", ExportContext(W, H))
    assert detect_format(f).name == "nerfstudio"
    (back,) = read_cameras(f)
    assert back.mode == mode and back.name == "arc"
    np.testing.assert_allclose(back.c2w, c2w, atol=1e-12)
    np.testing.assert_allclose(back.K, K, atol=1e-12)
    assert (back.time is None) == (time is None)
    if time is not None:
        np.testing.assert_array_equal(back.time, time)
    frame = json.loads(f.read_text())["frames"][0]
    assert frame["w"] == W and frame["file_path"] == "images/frame_00001.png"


# ------------------------------------------------------------------------------------- camera_path.json
def test_reads_viewer_camera_path(tmp_path):
    c2w, K = known_path(square=True)
    f = tmp_path / "camera_path.json"
    f.write_text(json.dumps(viewer_camera_path(c2w, K), indent=2))
    assert '"camera_path"' not in f.read_text()[:4096]  # keyframes first: the detector must look further
    assert detect_format(f).name == "camera-path"
    (traj,) = read_cameras(f)
    assert traj.mode == "global" and traj.time is None
    check_known(traj, c2w, K)


def test_camera_path_render_time_maps_to_frames(tmp_path):
    c2w, K = known_path(square=True)
    data = viewer_camera_path(c2w, K)
    for t, cam in enumerate(data["camera_path"]):
        cam["render_time"] = t / (T - 1) * 0.5
    f = tmp_path / "camera_path.json"
    f.write_text(json.dumps(data))
    assert read_cameras(f)[0].time is None  # the clip length is unknown
    (traj,) = read_cameras(f, ctx=ImportContext(num_frames=41))
    np.testing.assert_allclose(traj.time, np.linspace(0, 20, T))


@pytest.mark.parametrize("mode", ["global", "relative"])
def test_camera_path_round_trip(tmp_path, mode):
    c2w, K = known_path(square=True)
    time = np.linspace(3, 0, T) if mode == "relative" else None
    traj = Trajectory(c2w, K, time, mode, "arc")
    f = write_cameras(traj, tmp_path / "camera_path.json", "camera-path", ExportContext(W, H, fps=30))
    assert detect_format(f).name == "camera-path"
    (back,) = read_cameras(f)
    assert back.mode == mode and back.name == "arc"
    np.testing.assert_allclose(back.c2w, c2w, atol=1e-12)
    np.testing.assert_allclose(back.K, K, atol=1e-9)
    if time is not None:
        np.testing.assert_array_equal(back.time, time)
    data = json.loads(f.read_text())
    assert data["seconds"] == pytest.approx(T / 30) and len(data["keyframes"]) == T


def test_camera_path_writer_refuses_what_it_cannot_hold(tmp_path):
    c2w, K = known_path()  # fx != fy, off-centre principal point
    with pytest.raises(InputError, match="frame 0 has fx=400.*write transforms.json instead"):
        write_cameras(Trajectory(c2w, K), tmp_path / "c.json", "camera-path", ExportContext(W, H))
    assert not (tmp_path / "c.json").exists()


# ------------------------------------------------------------------------------------------- malformed
def _transforms(edit):
    c2w, K = known_path()
    data = seva_transforms(c2w, K)
    edit(data)
    return data


def _path(edit):
    c2w, K = known_path(square=True)
    data = viewer_camera_path(c2w, K)
    edit(data)
    return data


def _scaled(fr):
    fr["transform_matrix"] = (np.array(fr["transform_matrix"]) * np.diag([1.3, 1, 1, 1])).tolist()


MALFORMED = {
    "missing_matrix": (
        _transforms(lambda d: d["frames"][4].pop("transform_matrix")),
        r"frames\[4\]: missing",
    ),
    "nan_matrix": (
        _transforms(lambda d: d["frames"][2]["transform_matrix"][1].__setitem__(2, float("nan"))),
        r"frames\[2\].transform_matrix has non-finite",
    ),
    "short_matrix": (
        _transforms(lambda d: d["frames"][1]["transform_matrix"][0].pop()),
        r"frames\[1\].transform_matrix must be a 4x4",
    ),
    "non_rigid": (
        _transforms(lambda d: _scaled(d["frames"][6])),
        r"frames\[6\].transform_matrix is not a rigid",
    ),
    "missing_focal": (_transforms(lambda d: d["frames"][3].pop("fl_x")), r"frames\[3\]: missing 'fl_x'"),
    "fisheye": (_transforms(lambda d: d.__setitem__("camera_model", "OPENCV_FISHEYE")), r"camera_model"),
    "bad_applied": (
        _transforms(lambda d: d.__setitem__("applied_transform", [[2, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0]])),
        r"applied_transform is not a rigid",
    ),
    "path_missing_fov": (_path(lambda d: d["camera_path"][5].pop("fov")), r"camera_path\[5\]: missing 'fov'"),
    "path_fov_200": (
        _path(lambda d: d["camera_path"][0].__setitem__("fov", 200)),
        r"camera_path\[0\].fov must",
    ),
    "path_15_numbers": (
        _path(lambda d: d["camera_path"][2]["camera_to_world"].pop()),
        r"camera_path\[2\].camera_to_world must be a 4x4",
    ),
    "path_non_rigid": (
        _path(lambda d: d["camera_path"][7]["camera_to_world"].__setitem__(0, 3.0)),
        r"camera_path\[7\].camera_to_world is not a rigid",
    ),
    "path_equirectangular": (
        _path(lambda d: d.__setitem__("camera_type", "equirectangular")),
        r"camera_type",
    ),
    "path_no_height": (_path(lambda d: d.pop("render_height")), r"missing 'render_height'"),
}


@pytest.mark.parametrize("case", sorted(MALFORMED))
def test_malformed_one_line(tmp_path, case):
    data, match = MALFORMED[case]
    f = tmp_path / ("camera_path.json" if case.startswith("path") else "transforms.json")
    f.write_text(json.dumps(copy.deepcopy(data)))
    fmt = "camera-path" if case.startswith("path") else "nerfstudio"
    with pytest.raises(InputError, match=match) as e:
        read_cameras(f, fmt)
    assert str(f) in str(e.value) and "\n" not in str(e.value)


# ------------------------------------------------------------------------------------------- detection
def test_detectors_do_not_collide(tmp_path):
    """Each file is claimed by its own format only; gsdit's and other tools' JSON by none of these."""

    mine = ("nerfstudio", "camera-path", "gen3c", "uni3c", "realestate10k")
    c2w, K = known_path(square=True)
    traj = Trajectory(c2w, K, None, "global", "arc")
    files = {}
    for fmt, name in [("nerfstudio", "transforms.json"), ("camera-path", "camera_path.json")]:
        files[fmt] = write_cameras(traj, tmp_path / name, fmt, ExportContext(W, H))
    files["realestate10k"] = write_cameras(traj, tmp_path / "re10k.txt", "realestate10k", ExportContext(W, H))
    files["viewer"] = tmp_path / "viewer.json"
    files["viewer"].write_text(json.dumps(viewer_camera_path(c2w, K), indent=2))
    save_trajectory(traj, files.setdefault("gsdit", tmp_path / "trajectory.json"))
    others = {
        "recammaster.json": {
            f"frame{i}": {"cam01": "[1 0 0 0] [0 1 0 0] [0 0 1 0] [0 0 0 1] "} for i in range(3)
        },
        "neoverse_keys.json": {"mode": "relative", "num_frames": 81, "keyframes": [{"0": [{"static": {}}]}]},
        "neoverse_matrices.json": {
            "mode": "global",
            "trajectory": {"frame_indices": [0], "frame_matrices": [np.eye(4).tolist()]},
        },
    }
    for name, data in others.items():
        (tmp_path / name).write_text(json.dumps(data))
        files[name] = tmp_path / name
    for key, f in files.items():
        head = f.read_text()[:4096]
        claimed = {n for n in mine if formats()[n].detect(f, head)}
        expected = {"viewer": {"camera-path"}}.get(key, {key} if key in mine else set())
        assert claimed == expected, (key, claimed)
