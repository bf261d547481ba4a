"""gsdit render with other tools' camera files, arcball:all and re-timing: what the issue's acceptance asks.

A render through a file of another tool must equal the render through that file converted to gsdit JSON
by ``gsdit trajectory convert`` (the same cameras, frame for frame)."""

import json

import numpy as np
import pytest
from camera.test_formats_recammaster import known_path, write_file
from cli_run import run

from gsdit.camera import load_trajectory
from gsdit.field import render_field
from gsdit.io.video import read_video, write_video
from gsdit.pipeline.field import build_field
from gsdit.pipeline.options import ClipOptions, DepthOptions, FieldOptions
from gsdit.pipeline.source import load_source, with_depth
from gsdit.pipeline.trajectories import subject_depth
from gsdit.synth import make_scene, render_scene

T, H, W = 9, 48, 64


@pytest.fixture(scope="module")
def clip(tmp_path_factory):
    d = tmp_path_factory.mktemp("clip")
    r = render_scene(make_scene(seed=4, num_frames=T, height=H, width=W))
    write_video(d / "clip.mp4", r.rgb, fps=8, crf=12)
    np.save(d / "depth.npy", r.depth)
    return d, r


def _render(clip_dir, out, *cams):
    return ["render", clip_dir / "clip.mp4", "--depth", clip_dir / "depth.npy", "--out", out, *cams]


def _camera(out):
    """The one camera folder of an output folder."""
    (folder,) = [p for p in out.iterdir() if p.is_dir()]
    return folder


def _cameras(out):
    return json.loads((out / "summary.json").read_text())["cameras"]


def _same_render(clip_dir, a, b):
    """The same cameras exactly, hence the same guidance: both cameras rendered from the clip's field are
    equal frame for frame. (The videos are compared only roughly: x264 in one long process does not always
    code equal frames to equal bytes — seen after a multi-camera render — so bitwise video equality is no
    test of the cameras.)"""
    ta, tb = load_trajectory(a / "trajectory.json"), load_trajectory(b / "trajectory.json")
    np.testing.assert_allclose(ta.c2w, tb.c2w, atol=1e-9)
    assert (ta.K is None) == (tb.K is None) and (ta.time is None) == (tb.time is None)
    clip = with_depth(
        load_source(ClipOptions(video=clip_dir / "clip.mp4")), DepthOptions(depth=str(clip_dir / "depth.npy"))
    )
    field = build_field(clip, FieldOptions())
    np.testing.assert_array_equal(render_field(field, ta).rgb, render_field(field, tb).rgb)
    va, _ = read_video(a / "guidance.mp4")
    vb, _ = read_video(b / "guidance.mp4")
    mse = np.mean((va.astype(np.float64) - vb) ** 2)
    assert 10 * np.log10(255**2 / max(mse, 1e-12)) > 30


def test_recammaster_camera_renders_as_its_conversion(clip, tmp_path, capsys):
    d, _ = clip
    cams = {f"cam{i:02d}": known_path(24, phase=0.3 * i) for i in range(1, 11)}
    write_file(tmp_path / "camera_extrinsics.json", cams)
    code, _, err = run(
        _render(d, tmp_path / "a", "-t", tmp_path / "camera_extrinsics.json", "--camera", "cam03"), capsys
    )
    assert code == 0, err
    argv = ["trajectory", "convert", tmp_path / "camera_extrinsics.json", tmp_path / "cam03.json"]
    code, _, err = run([*argv, "--camera", "cam03", "--frames", T, "--size", f"{H}x{W}"], capsys)
    assert code == 0, err
    code, _, err = run(_render(d, tmp_path / "b", "-t", tmp_path / "cam03.json"), capsys)
    assert code == 0, err
    _same_render(d, _camera(tmp_path / "a"), _camera(tmp_path / "b"))
    traj = load_trajectory(_camera(tmp_path / "a") / "trajectory.json")
    np.testing.assert_allclose(traj.c2w[0], np.eye(4), atol=1e-9)  # anchored: starts at the source camera
    assert np.linalg.norm(traj.c2w[-1, :3, 3]) > 0.1  # and moves


def test_all_ten_recammaster_cameras(clip, tmp_path, capsys):
    d, _ = clip
    write_file(
        tmp_path / "camera_extrinsics.json", {f"cam{i:02d}": known_path(12, 0.2 * i) for i in range(1, 11)}
    )
    code, _, err = run(_render(d, tmp_path / "o", "-t", tmp_path / "camera_extrinsics.json"), capsys)
    assert code == 0, err
    assert len(_cameras(tmp_path / "o")) == 10


def test_trajectorycrafter_txt_renders_as_its_conversion(clip, tmp_path, capsys):
    d, r = clip
    (tmp_path / "traj.txt").write_text("0 -5 -10\n0 10 20\n0 0.1 0.2\n")
    cams = ["-t", tmp_path / "traj.txt", "--from", "trajectorycrafter"]
    code, _, err = run(_render(d, tmp_path / "a", *cams), capsys)
    assert code == 0, err
    d0 = subject_depth(r.depth[0])  # what render passes as the radius of TrajectoryCrafter
    argv = [
        "trajectory",
        "convert",
        tmp_path / "traj.txt",
        tmp_path / "tc.json",
        "--from",
        "trajectorycrafter",
    ]
    code, _, err = run([*argv, "--frames", T, "--size", f"{H}x{W}", "--subject", repr(d0)], capsys)
    assert code == 0, err
    code, _, err = run(_render(d, tmp_path / "b", "-t", tmp_path / "tc.json"), capsys)
    assert code == 0, err
    _same_render(d, _camera(tmp_path / "a"), _camera(tmp_path / "b"))


def test_traj_txt_without_from_asks_for_it(clip, tmp_path, capsys):
    d, _ = clip
    (tmp_path / "traj.txt").write_text("0 5\n0 10\n0 0.1\n")
    code, _, err = run(_render(d, tmp_path / "o", "-t", tmp_path / "traj.txt"), capsys)
    assert code == 2 and "--from" in err and not (tmp_path / "o").exists()


def test_arcball_all_gives_eight_cameras(clip, tmp_path, capsys):
    d, _ = clip
    code, _, err = run(_render(d, tmp_path / "o", "-t", "arcball:all:10"), capsys)
    assert code == 0, err
    names = [c["name"] for c in _cameras(tmp_path / "o")]
    assert len(names) == 8 and names[0] == "arcball-left-10"


def test_retimed_cameras_render_their_source_times(clip, tmp_path, capsys):
    d, _ = clip
    cams = ["-t", "static|slow:2", "-t", "arcball:left|freeze:4", "-t", "static|reverse"]
    code, _, err = run(_render(d, tmp_path / "o", *cams), capsys)
    assert code == 0, err
    folders = {c["name"]: tmp_path / "o" / c["folder"] for c in _cameras(tmp_path / "o")}
    times = {n: load_trajectory(f / "trajectory.json").source_times() for n, f in folders.items()}
    slow, freeze, rev = (times[n] for n in folders)
    np.testing.assert_allclose(slow, np.arange(2 * (T - 1) + 1) / 2)
    np.testing.assert_allclose(freeze, np.full(T, 4.0))
    np.testing.assert_allclose(rev, np.arange(T)[::-1])
    video, _ = read_video(folders[list(folders)[0]] / "guidance.mp4")
    assert len(video) == 2 * (T - 1) + 1


def test_export_cameras_beside_each_video(clip, tmp_path, capsys):
    d, _ = clip
    cams = ["-t", "arcball:left", "-t", "zoom:1.5", "--export-cameras", "nerfstudio"]
    cams += ["--export-cameras", "camera-path", "--export-cameras", "realestate10k"]
    code, _, err = run(_render(d, tmp_path / "o", *cams), capsys)
    assert code == 0, err
    from gsdit.camera.formats import ImportContext, read_cameras

    ctx = ImportContext(num_frames=T, width=W, height=H)
    for cam in _cameras(tmp_path / "o"):
        folder = tmp_path / "o" / cam["folder"]
        want = load_trajectory(folder / "trajectory.json")
        files = json.loads((tmp_path / "o" / "summary.json").read_text())["files"]
        for name in ("transforms.json", "camera_path.json", "realestate10k.txt"):
            assert f"{cam['folder']}/{name}" in files  # listed in the manifest as gsdit's
            (got,) = read_cameras(folder / name, ctx=ctx)
            np.testing.assert_allclose(got.c2w, want.c2w, atol=1e-6)
            if want.K is not None:
                np.testing.assert_allclose(got.K, want.K, atol=1e-4)
