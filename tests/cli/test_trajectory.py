"""gsdit trajectory preview / convert / validate, and --export-cameras."""

import json

import numpy as np
from cli_run import run

from gsdit.camera import load_trajectory, make_trajectory, save_trajectory


def test_convert_gsdit_to_gsdit_is_the_identity(tmp_path, capsys):
    save_trajectory(make_trajectory("arcball:down-left", 21, None, 64, 48), tmp_path / "a.json")
    code, out, err = run(["trajectory", "convert", tmp_path / "a.json", tmp_path / "b.json"], capsys)
    assert code == 0, err
    a, b = load_trajectory(tmp_path / "a.json"), load_trajectory(tmp_path / "b.json")
    np.testing.assert_array_equal(a.c2w, b.c2w)


def test_convert_needs_a_known_output_format(tmp_path, capsys):
    save_trajectory(make_trajectory("static", 3, None, 64, 48), tmp_path / "a.json")
    code, _, err = run(["trajectory", "convert", tmp_path / "a.json", tmp_path / "b.yaml"], capsys)
    assert code == 2 and "--to" in err
    assert not (tmp_path / "b.yaml").exists()


def test_validate_prints_and_draws(tmp_path, capsys):
    save_trajectory(make_trajectory("zoom:2", 5, None, 64, 48), tmp_path / "z.json")
    code, out, err = run(["trajectory", "validate", tmp_path / "z.json", "--size", "48x64"], capsys)
    assert code == 0, err
    assert "5 frames" in out and "fx" in out and "OpenCV" in out
    assert (tmp_path / "z.json.preview.png").read_bytes()[:4] == b"\x89PNG"


def test_validate_refuses_a_broken_file(tmp_path, capsys):
    (tmp_path / "t.json").write_text(json.dumps({"format": "gsdit-trajectory", "version": 1, "frames": []}))
    code, _, err = run(["trajectory", "validate", tmp_path / "t.json"], capsys)
    assert code == 2 and err.strip().startswith("error:") and "t.json" in err


def test_preview_takes_files_and_presets(tmp_path, capsys):
    save_trajectory(make_trajectory("orbit:up:15", 9, None, 512, 320), tmp_path / "o.json")
    argv = [
        "trajectory",
        "preview",
        tmp_path / "o.json",
        "arcball:left",
        "--frames",
        "9",
        "--out",
        tmp_path / "p.png",
    ]
    code, out, err = run(argv, capsys)
    assert code == 0, err
    assert "orbit-up-15" in out and "arcball-left-30" in out


def test_export_cameras_refuses_formats_it_cannot_write(tmp_path, capsys):
    argv = ["render", tmp_path / "missing.mp4", "-t", "static", "--out", tmp_path / "o"]
    for fmt, needle in (("gsdit", "trajectory.json"), ("nope", "unknown camera format")):
        code, _, err = run([*argv, "--export-cameras", fmt], capsys)
        assert code == 2 and needle in err, err
