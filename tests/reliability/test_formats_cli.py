"""Malformed camera files through the CLI: `gsdit trajectory validate` and `gsdit render -t FILE` answer
with one line naming the file and what is wrong, exit 2, and write nothing (the preview PNG included)."""

import json

import pytest
from harness import assert_refused

BAD = {
    "realestate10k": ("cams.txt", "https://x\n0 0.5 0.5 0.5 0.5 0 0 1 0 0 0 0 1 0 0 0 0 1\n"),
    "nerfstudio": ("transforms.json", json.dumps({"frames": [{"transform_matrix": [[1, 0], [0, 1]]}]})),
    "camera-path": (
        "camera_path.json",
        json.dumps({"render_height": 48, "render_width": 64, "camera_path": []}),
    ),
    "recammaster": ("camera_extrinsics.json", json.dumps({"frame0": {"cam01": "[1 0 0 0] [0 1 0 0]"}})),
    "trajectorycrafter": ("traj.txt", "0 1\n0 nan\n0 1\n"),
    "neoverse": ("neo.json", json.dumps({"mode": "relative", "num_frames": 9, "keyframes": [{"3": []}]})),
    "gen3c": ("path.json", json.dumps({"path": [{"R": [0, 0, 0, 0], "T": [0, 0, 0], "fov": 50}]})),
    "das": ("das.txt", "trans 0 0\n"),
    "uni3c": ("cam_info.json", json.dumps({"intrinsic": [[1, 0], [0, 1]], "extrinsic": [], "height": 4})),
}


@pytest.mark.parametrize("fmt", sorted(BAD))
def test_formats_cli_malformed_file(fmt, tmp_path, capsys):
    """A malformed file of each format: gsdit 0.1 could not read these formats at all (defect before)."""
    name, text = BAD[fmt]
    (tmp_path / name).write_text(text)
    argv = ["trajectory", "validate", tmp_path / name, "--from", fmt]
    assert_refused(argv, tmp_path, capsys, name)
