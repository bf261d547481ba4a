"""Every format's files are recognised by exactly one detector (the two traj.txt formats by both, so that
--from is asked for), across all the formats gsdit reads."""

import json

import numpy as np
import pytest

from gsdit.camera import make_trajectory
from gsdit.camera.formats import ExportContext, detect_format, formats, write_cameras
from gsdit.errors import InputError

W, H = 64, 48
I16 = list(np.eye(4).reshape(-1))


def _samples(d):
    traj = make_trajectory("arcball:left", 21, None, W, H)
    traj = type(traj)(traj.c2w, np.repeat(np.array([[50.0, 0, 32], [0, 50.0, 24], [0, 0, 1]])[None], 21, 0))
    ctx = ExportContext(width=W, height=H)
    out = {}
    for name, file in (("gsdit", "t.json"), ("nerfstudio", "transforms.json"), ("camera-path", "cp.json")):
        out[name] = write_cameras(traj, d / file, name, ctx)
    out["realestate10k"] = write_cameras(traj, d / "re.txt", "realestate10k", ctx)
    ue = "[1 0 0 0] [0 1 0 0] [0 0 1 0] [0 0 0 1] "
    (d / "camera_extrinsics.json").write_text(json.dumps({f"frame{i}": {"cam01": ue} for i in range(3)}))
    out["recammaster"] = d / "camera_extrinsics.json"
    neo = {
        "mode": "relative",
        "num_frames": 21,
        "keyframes": [{"0": [{"static": {}}]}, {"20": [{"pan_left": {}}]}],
    }
    (d / "neo.json").write_text(json.dumps(neo))
    out["neoverse"] = d / "neo.json"
    path = [{"R": [0, 0, 0, 1], "T": [0, 0, t], "fov": 50, "timestamp": t} for t in range(4)]
    (d / "gen3c.json").write_text(json.dumps({"loop": False, "path": path, "spline_order": 1}))
    out["gen3c"] = d / "gen3c.json"
    uni = {"intrinsic": [[50, 0, 32], [0, 50, 24], [0, 0, 1]], "extrinsic": [np.eye(4).tolist()] * 3}
    (d / "cam_info.json").write_text(json.dumps({**uni, "height": H, "width": W}))
    out["uni3c"] = d / "cam_info.json"
    (d / "das.txt").write_text("trans 0 0 0.5 0 48; rot y 20 0 48")
    out["das"] = d / "das.txt"
    moves = {"format": "gsdit-moves", "version": 1, "keyframes": [{"frame": 0, "moves": ["static"]}]}
    (d / "moves.json").write_text(json.dumps(moves))
    out["gsdit-moves"] = d / "moves.json"
    return out


def test_each_sample_has_one_format(tmp_path):
    samples = _samples(tmp_path)
    assert set(samples) | {"trajectorycrafter", "viewcrafter"} == set(formats())  # every format covered
    for name, path in samples.items():
        assert detect_format(path).name == name, path.name


def test_a_camera_path_with_long_keyframes_is_still_a_camera_path(tmp_path):
    """nerfstudio's viewer writes "keyframes" first: past the first bytes a detector sees."""
    key = {"matrix": I16, "fov": 50, "aspect": 1.33, "properties": "[]" * 40}
    doc = {
        "default_fov": 50,
        "default_transition_sec": 2,
        "keyframes": [key] * 40,
        "camera_type": "perspective",
        "render_height": H,
        "render_width": W,
        "camera_path": [{"camera_to_world": I16, "fov": 50, "aspect": 1.33}] * 3,
        "fps": 24,
        "seconds": 1,
    }
    (tmp_path / "camera_path.json").write_text(json.dumps(doc))
    assert len(json.dumps(doc)) > 4096
    assert detect_format(tmp_path / "camera_path.json").name == "camera-path"


def test_the_two_traj_txt_formats_ask_for_from(tmp_path):
    (tmp_path / "traj.txt").write_text("0 10 20\n0 5 10\n0 0.1 0.2\n")
    with pytest.raises(InputError, match="trajectorycrafter, viewcrafter; pass --from"):
        detect_format(tmp_path / "traj.txt")


def test_an_unknown_file_names_the_formats(tmp_path):
    (tmp_path / "x.json").write_text('{"hello": 1}')
    with pytest.raises(InputError, match="pass --from; formats: .*realestate10k"):
        detect_format(tmp_path / "x.json")
