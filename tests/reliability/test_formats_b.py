"""Malformed camera-path files of ReCamMaster, TrajectoryCrafter/ViewCrafter, NeoVerse and Diffusion as
Shader: each is answered by one InputError line naming the file and the line or key.

Categories: ``recammaster``, ``crafter`` (both traj.txt readers), ``neoverse``, ``das``. gsdit read none of
these formats before (every case is a "defect before": the file could not be read at all).
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from gsdit.camera.formats import ImportContext, detect_format, read_cameras
from gsdit.camera.formats.das import parse_das
from gsdit.errors import InputError

EYE = "[1 0 0 0] [0 1 0 0] [0 0 1 0] [100 0 50 1] "
ROWS3 = "[1 0 0 0] [0 1 0 0] [0 0 1 0]"
I4 = np.eye(4).tolist()
DEPTH = ImportContext(subject_depth=2.0)


def _raises(match, path, fmt=None, ctx=None):
    with pytest.raises(InputError, match=match) as e:
        read_cameras(path, fmt, ctx)
    assert "\n" not in str(e.value) and str(path) in str(e.value)


def _recam(tmp_path, **override):
    data = {f"frame{t}": {"cam01": EYE, "cam02": EYE} for t in range(3)}
    for key, value in override.items():
        frame, cam = key.split("__")
        data[frame][cam] = value
    path = tmp_path / "camera_extrinsics.json"
    path.write_text(json.dumps(data))
    return path


def _neo(tmp_path, data):
    path = tmp_path / "traj.json"
    path.write_text(json.dumps(data))
    return path


def _txt(tmp_path, text, name="traj.txt"):
    path = tmp_path / name
    path.write_text(text)
    return path


KF = [{"0": [{"static": {}}]}, {"80": [{"pan_left": {"angle": 10}}]}]


# --- ReCamMaster ----------------------------------------------------------------------------------------


def test_recammaster_nan_value(tmp_path):
    """A NaN in a matrix string (defect before)."""
    _raises(
        r"frame1\.cam02: values must be finite",
        _recam(tmp_path, frame1__cam02=ROWS3 + " [nan 0 0 1]"),
    )


def test_recammaster_three_rows(tmp_path):
    """A matrix string of 3 rows (defect before)."""
    _raises(
        r"frame2\.cam01: expected 4 bracketed rows",
        _recam(tmp_path, frame2__cam01=ROWS3),
    )


def test_recammaster_non_rigid(tmp_path):
    """A scaled rotation (defect before)."""
    _raises(
        r"frame0\.cam01: .*not a rotation",
        _recam(tmp_path, frame0__cam01="[2 0 0 0]" + ROWS3[9:] + " [0 0 0 1]"),
    )


def test_recammaster_missing_frame(tmp_path):
    """frame1 absent between frame0 and frame2 (defect before)."""
    path = _recam(tmp_path)
    data = json.loads(path.read_text())
    del data["frame1"]
    path.write_text(json.dumps(data))
    _raises("frame1 is missing", path)


def test_recammaster_missing_camera(tmp_path):
    """A frame without one of the cameras (defect before)."""
    path = _recam(tmp_path)
    data = json.loads(path.read_text())
    del data["frame2"]["cam02"]
    path.write_text(json.dumps(data))
    _raises("frame2 has no cam02", path)


def test_recammaster_unknown_camera(tmp_path):
    """--camera cam07 of a file with cam01, cam02 (defect before)."""
    _raises("no camera 'cam07'; it holds cam01, cam02", _recam(tmp_path), ctx=ImportContext(camera="cam07"))


def test_recammaster_truncated_json(tmp_path):
    """A file cut off mid-way (defect before)."""
    path = _recam(tmp_path)
    path.write_text(path.read_text()[:60])
    _raises("not valid JSON", path, "recammaster")


# --- TrajectoryCrafter / ViewCrafter --------------------------------------------------------------------


def test_crafter_detection_asks_for_from(tmp_path):
    """Three lines of numbers, read differently by the two tools: --from is asked for (defect before)."""
    path = _txt(tmp_path, "0 10\n0 20\n0 0.2\n")
    with pytest.raises(InputError, match="could be any of trajectorycrafter, viewcrafter; pass --from") as e:
        detect_format(path)
    assert "\n" not in str(e.value)


@pytest.mark.parametrize("fmt", ["trajectorycrafter", "viewcrafter"])
def test_crafter_wrong_line_count(tmp_path, fmt):
    """Two lines instead of three (defect before)."""
    _raises("expected 3 lines of numbers, got 2", _txt(tmp_path, "0 1\n0 1\n"), fmt, DEPTH)


@pytest.mark.parametrize("fmt", ["trajectorycrafter", "viewcrafter"])
def test_crafter_nan(tmp_path, fmt):
    """A NaN on line 2 (defect before)."""
    _raises("line 2: values must be finite", _txt(tmp_path, "0 1\n0 nan\n0 1\n"), fmt, DEPTH)


@pytest.mark.parametrize("fmt", ["trajectorycrafter", "viewcrafter"])
def test_crafter_word(tmp_path, fmt):
    """A word among the numbers (defect before)."""
    _raises("line 3: expected numbers", _txt(tmp_path, "0 1\n0 1\n0 one\n"), fmt, DEPTH)


@pytest.mark.parametrize("fmt", ["trajectorycrafter", "viewcrafter"])
def test_crafter_single_value(tmp_path, fmt):
    """A line of one value, which neither tool can interpolate (defect before)."""
    _raises("line 1: needs at least 2 values", _txt(tmp_path, "5\n0 1\n0 1\n"), fmt, DEPTH)


@pytest.mark.parametrize("fmt", ["trajectorycrafter", "viewcrafter"])
def test_crafter_no_depth(tmp_path, fmt):
    """No subject depth to scale the radius by (defect before)."""
    _raises("needs the clip's depth", _txt(tmp_path, "0 1\n0 1\n0 1\n"), fmt)


# --- NeoVerse -------------------------------------------------------------------------------------------


def test_neoverse_bad_mode(tmp_path):
    """mode "orbit" (defect before)."""
    _raises("mode must be 'relative' or 'global'", _neo(tmp_path, {"mode": "orbit", "keyframes": KF}))


def test_neoverse_missing_path(tmp_path):
    """Neither keyframes nor trajectory (defect before)."""
    _raises("needs 'keyframes' or 'trajectory'", _neo(tmp_path, {"name": "x"}), "neoverse")


def test_neoverse_last_keyframe_wrong(tmp_path):
    """The last keyframe is not num_frames − 1 (defect before)."""
    data = {"keyframes": [KF[0], {"40": [{"pan_left": {}}]}]}
    _raises("the last 80", _neo(tmp_path, data), "neoverse")


def test_neoverse_unknown_operation(tmp_path):
    """An operation NeoVerse does not have (defect before)."""
    data = {"keyframes": [KF[0], {"80": [{"zoom_in": {}}]}]}
    _raises(r"keyframes\[1\]\.80\[0\]: unknown operation 'zoom_in'", _neo(tmp_path, data), "neoverse")


def test_neoverse_nan_angle(tmp_path):
    """A NaN angle, written as the non-standard JSON literal NaN (defect before)."""
    path = _neo(tmp_path, {"keyframes": [KF[0], {"80": [{"pan_left": {"angle": 1}}]}]})
    path.write_text(path.read_text().replace('"angle": 1', '"angle": NaN'))
    _raises(r"pan_left\.angle must be a finite number", path, "neoverse")


def test_neoverse_counts_differ(tmp_path):
    """Two frame indices, one matrix (defect before)."""
    data = {"trajectory": {"frame_indices": [0, 5], "frame_matrices": [np.eye(4).tolist()]}}
    _raises(r"frame_matrices must be \[2,4,4\]", _neo(tmp_path, data), "neoverse")


def test_neoverse_non_rigid_matrix(tmp_path):
    """A matrix with a scaled rotation (defect before)."""
    data = {
        "trajectory": {
            "frame_indices": [0, 5],
            "frame_matrices": [I4, (2 * np.eye(4)).tolist()],
        }
    }
    _raises(r"frame_matrices\[1\] is not a rigid c2w", _neo(tmp_path, data), "neoverse")


def test_neoverse_npz_outside_folder(tmp_path):
    """trajectory.file pointing out of the JSON's folder (defect before)."""
    _raises("leaves its folder", _neo(tmp_path, {"trajectory": {"file": "../cams.npz"}}), "neoverse")


def test_neoverse_npz_object_array(tmp_path):
    """An npz whose arrays are pickled objects: never unpickled (defect before)."""
    np.savez(
        tmp_path / "c.npz", frame_indices=np.array([0, 1], dtype=object), frame_matrices=np.zeros((2, 4, 4))
    )
    path = _neo(tmp_path, {"trajectory": {"file": "c.npz"}})
    with pytest.raises(InputError, match="not a readable .npz"):
        read_cameras(path, "neoverse")


def test_neoverse_zoom_without_K(tmp_path):
    """zoom_ratio with no clip K to scale (defect before)."""
    _raises("needs the clip's K", _neo(tmp_path, {"zoom_ratio": 2.0, "keyframes": KF}), "neoverse")


# --- Diffusion as Shader --------------------------------------------------------------------------------


def test_das_wrong_count(tmp_path):
    """trans with two numbers (defect before)."""
    _raises("expected 'trans dx dy dz", _txt(tmp_path, "trans 0 1", "m.txt"), "das")


def test_das_bad_axis(tmp_path):
    """rot about axis w (defect before)."""
    _raises("axis must be x, y or z", _txt(tmp_path, "rot w 10", "m.txt"))


def test_das_nan(tmp_path):
    """rot y nan (defect before)."""
    _raises("values must be finite", _txt(tmp_path, "rot y nan", "m.txt"), "das")


def test_das_equal_frames(tmp_path):
    """start = end, where DaS divides by zero (defect before)."""
    _raises("start and end frame must differ", _txt(tmp_path, "trans 0 0 1 10 10", "m.txt"), "das")


def test_das_preset_string_unknown_operation():
    """The das:"..." preset with an unknown operation (defect before)."""
    with pytest.raises(InputError, match="unknown operation 'zoom'") as e:
        parse_das("trans 0 0 1; zoom 2")
    assert "\n" not in str(e.value)
