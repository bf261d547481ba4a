"""Reliability of the camera-path readers of RealEstate10K .txt, nerfstudio transforms.json and
camera_path.json, GEN3C path JSON and Uni3C cam_info.json: damaged files are refused with one line that
names the file and the line or key.

Categories: ``counts`` (wrong number of values), ``nan`` (non-finite numbers), ``rigid`` (matrices that
are not rotations plus translations), ``keys`` (missing keys), ``quaternion`` (bad GEN3C rotations),
``values`` (numbers out of range or of the wrong kind), ``camera`` (camera models gsdit cannot render).
gsdit 0.1 read none of these formats (``--trajectory`` took only its own JSON), so every case is a
defect before: such a file was refused as "not gsdit-trajectory", never read.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from gsdit.camera import look_at
from gsdit.camera.formats import ImportContext, read_cameras
from gsdit.errors import InputError

W, H, T = 320, 180, 20
GL = np.diag([1.0, -1.0, -1.0, 1.0])


def _path() -> tuple[np.ndarray, np.ndarray]:  # [T,4,4] c2w looking at (0,0,4) from a sideways arc; [T] f
    c2w = np.stack([look_at([math.sin(0.05 * t), 0.1 * t, 0.2 * t], [0, 0, 4]) for t in range(T)])
    return c2w, np.linspace(300, 420, T)


def _refused(path, fmt, match, **ctx) -> str:
    with pytest.raises(InputError, match=match) as e:
        read_cameras(path, fmt, ImportContext(**ctx))
    msg = str(e.value)
    assert str(path) in msg and "\n" not in msg, msg
    return msg


# ---------------------------------------------------------------------------------- file builders
def _re10k(tmp_path, edit=None):
    c2w, f = _path()
    lines = ["https://www.youtube.com/watch?v=abc"]
    for t in range(T):
        w2c = np.linalg.inv(c2w[t])[:3].reshape(-1)
        lines.append(
            " ".join([str(1000 * t), *(f"{x:.9f}" for x in [f[t] / W, f[t] / H, 0.5, 0.5, 0, 0, *w2c])])
        )
    if edit:
        edit(lines)
    p = tmp_path / "re10k.txt"
    p.write_text("\n".join(lines) + "\n")
    return p


def _set(lines, i, j, value):
    parts = lines[i].split()
    parts[j] = value
    lines[i] = " ".join(parts)


def _transforms(tmp_path, edit=None):
    c2w, f = _path()
    frames = [
        {"transform_matrix": (c2w[t] @ GL).tolist(), "fl_x": f[t], "fl_y": f[t], "cx": W / 2, "cy": H / 2}
        for t in range(T)
    ]
    data = {"w": W, "h": H, "frames": frames}
    if edit:
        edit(data)
    p = tmp_path / "transforms.json"
    p.write_text(json.dumps(data))
    return p


def _camera_path(tmp_path, edit=None):
    c2w, f = _path()
    cams = [
        {
            "camera_to_world": (c2w[t] @ GL).reshape(-1).tolist(),
            "fov": math.degrees(2 * math.atan(H / 2 / f[t])),
        }
        for t in range(T)
    ]
    data = {"render_height": H, "render_width": W, "seconds": 1.0, "camera_path": cams}
    if edit:
        edit(data)
    p = tmp_path / "camera_path.json"
    p.write_text(json.dumps(data))
    return p


def _gen3c(tmp_path, edit=None):
    c2w, f = _path()
    path = [
        {
            "R": Rotation.from_matrix(c2w[t, :3, :3]).as_quat().tolist(),
            "T": c2w[t, :3, 3].tolist(),
            "fov": math.degrees(2 * math.atan(H / 2 / f[t])),
            "timestamp": (t + 1) / T,
        }
        for t in range(T)
    ]
    data = {"loop": False, "path": path, "spline_order": 3, "time": 0.0}
    if edit:
        edit(data)
    p = tmp_path / "gen3c.json"
    p.write_text(json.dumps(data))
    return p


def _uni3c(tmp_path, edit=None):
    c2w, f = _path()
    data = {
        "intrinsic": [[f[0], 0, W / 2], [0, f[0], H / 2], [0, 0, 1]],
        "extrinsic": np.linalg.inv(c2w).tolist(),
        "height": H,
        "width": W,
    }
    if edit:
        edit(data)
    p = tmp_path / "cam_info.json"
    p.write_text(json.dumps(data))
    return p


def test_builders_are_valid(tmp_path):
    """The undamaged files read, so that each case below fails for its damage only."""
    for build, fmt in [(_re10k, "realestate10k"), (_transforms, "nerfstudio"), (_camera_path, "camera-path")]:
        assert len(read_cameras(build(tmp_path), fmt)[0]) == T
    for build, fmt in [(_gen3c, "gen3c"), (_uni3c, "uni3c")]:
        assert len(read_cameras(build(tmp_path), fmt)[0]) == T


# ------------------------------------------------------------------------------------------ counts
def test_counts_realestate10k_short_line(tmp_path):
    """A RealEstate10K line with 18 numbers names its line (defect before)."""
    p = _re10k(tmp_path, lambda ls: ls.__setitem__(4, " ".join(ls[4].split()[:18])))
    _refused(p, "realestate10k", r"line 5: expected 19 numbers")


def test_counts_realestate10k_no_camera_lines(tmp_path):
    """A RealEstate10K file with only its URL line (defect before)."""
    _refused(_re10k(tmp_path, lambda ls: ls.__delitem__(slice(1, None))), "realestate10k", r"no camera lines")


def test_counts_nerfstudio_matrix_3x3(tmp_path):
    """A transform_matrix with 3 columns names its frame (defect before)."""
    p = _transforms(tmp_path, lambda d: [r.pop() for r in d["frames"][7]["transform_matrix"]])
    _refused(p, "nerfstudio", r"frames\[7\].transform_matrix must be a 4x4")


def test_counts_camerapath_15_numbers(tmp_path):
    """A camera_to_world of 15 numbers names its camera (defect before)."""
    p = _camera_path(tmp_path, lambda d: d["camera_path"][3]["camera_to_world"].pop())
    _refused(p, "camera-path", r"camera_path\[3\].camera_to_world must be a 4x4")


def test_counts_uni3c_intrinsics_per_frame(tmp_path):
    """Per-frame intrinsics whose count differs from the extrinsics' (defect before)."""
    p = _uni3c(tmp_path, lambda d: d.__setitem__("intrinsic", [d["intrinsic"]] * (T - 2)))
    _refused(p, "uni3c", r"'intrinsic' has 18 matrices for 20 extrinsics")


# --------------------------------------------------------------------------------------------- nan
def test_nan_realestate10k_pose(tmp_path):
    """NaN in a RealEstate10K pose names its line (defect before)."""
    _refused(_re10k(tmp_path, lambda ls: _set(ls, 6, 10, "nan")), "realestate10k", r"line 7: non-finite")


def test_nan_nerfstudio_matrix(tmp_path):
    """NaN (JSON's NaN literal) in a transform_matrix (defect before)."""
    p = _transforms(tmp_path, lambda d: d["frames"][2]["transform_matrix"][0].__setitem__(3, float("nan")))
    _refused(p, "nerfstudio", r"frames\[2\].transform_matrix has non-finite")


def test_nan_camerapath_fov(tmp_path):
    """An infinite fov in camera_path.json (defect before)."""
    p = _camera_path(tmp_path, lambda d: d["camera_path"][9].__setitem__("fov", float("inf")))
    _refused(p, "camera-path", r"camera_path\[9\].fov must be finite")


def test_nan_gen3c_position(tmp_path):
    """NaN in a GEN3C keyframe position (defect before)."""
    p = _gen3c(tmp_path, lambda d: d["path"][4]["T"].__setitem__(2, float("nan")))
    _refused(p, "gen3c", r"path\[4\].T has non-finite")


def test_nan_uni3c_extrinsic(tmp_path):
    """NaN in a Uni3C extrinsic (defect before)."""
    p = _uni3c(tmp_path, lambda d: d["extrinsic"][11][2].__setitem__(1, float("nan")))
    _refused(p, "uni3c", r"extrinsic\[11\] has non-finite")


# ------------------------------------------------------------------------------------------- rigid
def test_rigid_realestate10k_scaled_rotation(tmp_path):
    """A w2c whose rotation is scaled is refused, naming its line (defect before)."""
    p = _re10k(tmp_path, lambda ls: _set(ls, 3, 7, "1.7"))
    _refused(p, "realestate10k", r"line 4: the world-to-camera matrix is not a rigid transform")


def test_rigid_nerfstudio_mirrored(tmp_path):
    """A mirrored (det −1) transform_matrix (defect before)."""

    def mirror(d):
        d["frames"][5]["transform_matrix"] = (
            np.array(d["frames"][5]["transform_matrix"]) @ np.diag([-1, 1, 1, 1])
        ).tolist()

    _refused(_transforms(tmp_path, mirror), "nerfstudio", r"frames\[5\].transform_matrix is not a rigid")


def test_rigid_nerfstudio_applied_transform(tmp_path):
    """A scaling applied_transform cannot be undone into rigid poses (defect before)."""
    p = _transforms(
        tmp_path, lambda d: d.__setitem__("applied_transform", [[2, 0, 0, 0], [0, 2, 0, 0], [0, 0, 2, 0]])
    )
    _refused(p, "nerfstudio", r"applied_transform is not a rigid")


def test_rigid_camerapath_last_row(tmp_path):
    """A camera_to_world whose last row is not [0,0,0,1] (defect before)."""
    p = _camera_path(tmp_path, lambda d: d["camera_path"][0]["camera_to_world"].__setitem__(12, 0.5))
    _refused(p, "camera-path", r"camera_path\[0\].camera_to_world is not a rigid")


def test_rigid_uni3c_sheared(tmp_path):
    """A sheared Uni3C extrinsic (defect before)."""
    p = _uni3c(tmp_path, lambda d: d["extrinsic"][8][0].__setitem__(1, 0.4))
    _refused(p, "uni3c", r"extrinsic\[8\] is not a rigid")


# -------------------------------------------------------------------------------------------- keys
def test_keys_nerfstudio_no_focal(tmp_path):
    """fl_y neither at the top level nor in a frame (defect before)."""
    _refused(
        _transforms(tmp_path, lambda d: d["frames"][6].pop("fl_y")),
        "nerfstudio",
        r"frames\[6\]: missing 'fl_y'",
    )


def test_keys_nerfstudio_no_frames(tmp_path):
    """A transforms.json without frames (defect before)."""
    _refused(
        _transforms(tmp_path, lambda d: d.pop("frames")), "nerfstudio", r"'frames' must be a non-empty list"
    )


def test_keys_camerapath_no_render_width(tmp_path):
    """A camera_path.json without render_width (defect before)."""
    _refused(
        _camera_path(tmp_path, lambda d: d.pop("render_width")), "camera-path", r"missing 'render_width'"
    )


def test_keys_gen3c_no_fov(tmp_path):
    """A GEN3C keyframe without fov (defect before)."""
    _refused(_gen3c(tmp_path, lambda d: d["path"][10].pop("fov")), "gen3c", r"path\[10\]: missing 'fov'")


def test_keys_uni3c_no_width(tmp_path):
    """A cam_info.json without width (defect before)."""
    _refused(_uni3c(tmp_path, lambda d: d.pop("width")), "uni3c", r"missing 'width'")


def test_keys_invalid_json(tmp_path):
    """A truncated JSON file names its line (defect before)."""
    p = _transforms(tmp_path)
    p.write_text(p.read_text()[:-40])
    _refused(p, "nerfstudio", r"is not valid JSON \(line 1")


# -------------------------------------------------------------------------------------- quaternion
def test_quaternion_gen3c_zero(tmp_path):
    """A zero quaternion has no rotation (defect before)."""
    p = _gen3c(tmp_path, lambda d: d["path"][2].__setitem__("R", [0, 0, 0, 0]))
    _refused(p, "gen3c", r"path\[2\].R must be a non-zero quaternion")


def test_quaternion_gen3c_three_values(tmp_path):
    """A rotation of 3 values (Euler angles, not a quaternion) (defect before)."""
    p = _gen3c(tmp_path, lambda d: d["path"][6].__setitem__("R", [0.1, 0.2, 0.3]))
    _refused(p, "gen3c", r"path\[6\].R \(quaternion \[qx, qy, qz, qw\]\) must be a 4 list")


def test_quaternion_gen3c_strings(tmp_path):
    """Quaternion components given as strings (defect before)."""
    p = _gen3c(tmp_path, lambda d: d["path"][0].__setitem__("R", ["0", "0", "0", "1"]))
    _refused(p, "gen3c", r"path\[0\].R \(quaternion")


# ------------------------------------------------------------------------------------------ values
def test_values_realestate10k_word(tmp_path):
    """A word among a RealEstate10K line's numbers (defect before)."""
    _refused(
        _re10k(tmp_path, lambda ls: _set(ls, 2, 3, "half")),
        "realestate10k",
        r"line 3: 'half' is not a number",
    )


def test_values_realestate10k_zero_focal(tmp_path):
    """fx = 0 (defect before)."""
    _refused(_re10k(tmp_path, lambda ls: _set(ls, 1, 1, "0")), "realestate10k", r"line 2: focal lengths")


def test_values_realestate10k_half_size(tmp_path):
    """Only a width for the clip (defect before)."""
    _refused(_re10k(tmp_path), "realestate10k", r"give both the clip's width and height", width=640)


def test_values_camerapath_fov_180(tmp_path):
    """A vertical fov of 180° or more has no pinhole focal length (defect before)."""
    p = _camera_path(tmp_path, lambda d: d["camera_path"][1].__setitem__("fov", 180))
    _refused(p, "camera-path", r"camera_path\[1\].fov must be a vertical field of view below 180")


def test_values_gen3c_spline_order(tmp_path):
    """A spline order GEN3C does not have (defect before)."""
    _refused(
        _gen3c(tmp_path, lambda d: d.__setitem__("spline_order", 4)),
        "gen3c",
        r"spline_order must be 0, 1, 2 or 3",
    )


def test_values_uni3c_fractional_height(tmp_path):
    """A fractional image height (defect before)."""
    _refused(
        _uni3c(tmp_path, lambda d: d.__setitem__("height", 180.5)), "uni3c", r"height must be a whole number"
    )


# ------------------------------------------------------------------------------------------ camera
def test_camera_nerfstudio_fisheye(tmp_path):
    """A fisheye transforms.json is refused, not read as a pinhole (defect before)."""
    p = _transforms(tmp_path, lambda d: d.__setitem__("camera_model", "OPENCV_FISHEYE"))
    _refused(p, "nerfstudio", r"camera_model 'OPENCV_FISHEYE' is not a pinhole")


def test_camera_camerapath_equirectangular(tmp_path):
    """An equirectangular camera path is refused (defect before)."""
    p = _camera_path(tmp_path, lambda d: d.__setitem__("camera_type", "equirectangular"))
    _refused(p, "camera-path", r"camera_type 'equirectangular' is not a perspective")
