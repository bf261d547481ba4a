"""Reliability of the CLI's roof: output folders, sizes, options checked before work, signals.

Each case is a bad input or fault from the review of gsdit 0.1 (marked "defect before") or a cheap case that
was already answered well ("clean before"); see benchmarks/results/reliability.md.
"""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
from cli_run import run
from harness import assert_refused, snapshot
from paths import REPO


def _render(user_clip, out, *extra):
    return [
        "render",
        user_clip / "clip.mp4",
        "--depth",
        user_clip / "depth.npy",
        "-t",
        "static",
        "--out",
        out,
        *extra,
    ]


# -- output folders: no data loss ------------------------------------------------------------------------


def test_output_rerender_keeps_user_files(user_clip, tmp_path, capsys):
    """Rendering again into an earlier output folder deleted the user's files put there (defect before)."""
    out = tmp_path / "out"
    assert run(_render(user_clip, out), capsys)[0] == 0
    (out / "notes.txt").write_text("mine")
    assert_refused(_render(user_clip, out), tmp_path, capsys, "--out", "notes.txt", "--overwrite")
    code, _, err = run(_render(user_clip, out, "--overwrite"), capsys)
    assert code == 0, err
    assert (out / "notes.txt").read_text() == "mine"  # kept; gsdit's files replaced
    files = json.loads((out / "summary.json").read_text())["files"]
    assert "notes.txt" not in files and "static/guidance.mp4" in files


def test_output_rerender_replaces_own_folder(user_clip, tmp_path, capsys):
    """A gsdit output holding only gsdit's files is replaced whole, no --overwrite needed (clean before)."""
    out = tmp_path / "out"
    assert run(_render(user_clip, out, "-t", "zoom:1.2"), capsys)[0] == 0
    assert (out / "zoom-1.2").is_dir()
    code, _, err = run(_render(user_clip, out), capsys)
    assert code == 0, err
    assert not (out / "zoom-1.2").exists()  # gsdit's own camera of the earlier run


def test_output_overwrite_never_deletes_input(user_clip, tmp_path, capsys):
    """--overwrite with an --out that contains the input frames deleted the input (defect before)."""
    work = tmp_path / "work"
    work.mkdir()
    frames = work / "frames"
    frames.mkdir()
    for p in sorted((user_clip / "frames").iterdir()):
        (frames / p.name).write_bytes(p.read_bytes())
    argv = [
        "render",
        frames,
        "--depth",
        user_clip / "depth.npy",
        "-t",
        "static",
        "--out",
        work,
        "--overwrite",
    ]
    assert_refused(argv, tmp_path, capsys, "--out", "contains the input")
    argv = ["render", frames, "--depth", user_clip / "depth.npy", "-t", "static", "--out", frames / "o"]
    assert_refused(argv, tmp_path, capsys, "inside the input folder")


def test_output_foreign_folder_refused(user_clip, tmp_path, capsys):
    """A non-empty folder gsdit never wrote is refused without --overwrite (clean before)."""
    out = tmp_path / "photos"
    out.mkdir()
    (out / "a.jpg").write_bytes(b"x")
    assert_refused(_render(user_clip, out), tmp_path, capsys, "not written by gsdit")


def test_output_under_a_file(user_clip, tmp_path, capsys):
    """--out under a regular file gave a traceback after rendering (defect before)."""
    (tmp_path / "f").write_text("x")
    assert_refused(_render(user_clip, tmp_path / "f" / "out"), tmp_path, capsys, "not a folder")


def test_output_is_a_file(user_clip, tmp_path, capsys):
    """--out naming an existing file (clean before)."""
    (tmp_path / "f").write_text("x")
    assert_refused(_render(user_clip, tmp_path / "f"), tmp_path, capsys, "not a folder")


def test_output_not_writable(user_clip, tmp_path, capsys, monkeypatch):
    """--out in a read-only folder gave a traceback (defect before); root ignores modes: access() faked."""
    real = os.access
    monkeypatch.setattr(os, "access", lambda p, m: False if Path(p) == tmp_path else real(p, m))
    assert_refused(_render(user_clip, tmp_path / "out"), tmp_path, capsys, "not writable")


def test_output_preview_under_a_file(tmp_path, capsys):
    """trajectory preview --out under a file: traceback (defect before)."""
    (tmp_path / "f").write_text("x")
    argv = ["trajectory", "preview", "arcball:left", "--out", tmp_path / "f" / "c.png"]
    assert_refused(argv, tmp_path, capsys, "not a folder")


def test_output_synth_under_a_file(tmp_path, capsys):
    """synth dataset --out under a regular file: traceback (defect before)."""
    (tmp_path / "f").write_text("x")
    argv = ["synth", "dataset", "--out", tmp_path / "f" / "ds", "--num", "1", "--frames", "4", "--size", "32"]
    assert_refused(argv, tmp_path, capsys, "--out")


def test_output_disk_full_mid_render(user_clip, tmp_path, capsys, monkeypatch):
    """A full disk while writing the videos: traceback and a leftover (defect before)."""
    import errno

    import av

    real = av.open

    def full(path, mode="r", *a, **k):
        if "w" in str(mode):
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real(path, mode, *a, **k)

    monkeypatch.setattr(av, "open", full)
    assert_refused(_render(user_clip, tmp_path / "out"), tmp_path, capsys, "No space left on device")


# -- sizes and counts that would never finish ------------------------------------------------------------


def test_size_too_large(user_clip, tmp_path, capsys):
    """--size 100000x100000 tried to allocate 419 GiB (defect before)."""
    argv = _render(user_clip, tmp_path / "out", "--size", "100000x100000")
    assert_refused(argv, tmp_path, capsys, "--size", "Mpx")


def test_size_malformed(user_clip, tmp_path, capsys):
    """--size 320 / 0x10 / axb (clean before)."""
    for bad in ("320", "0x10", "axb"):
        assert_refused(_render(user_clip, tmp_path / "out", "--size", bad), tmp_path, capsys, "--size")


def test_frames_preview_never_returns(tmp_path, capsys):
    """trajectory preview --frames 100000000 never returned (defect before)."""
    argv = ["trajectory", "preview", "arcball:left", "--frames", "100000000", "--out", tmp_path / "c.png"]
    assert_refused(argv, tmp_path, capsys, "--frames")


def test_frames_negative(user_clip, tmp_path, capsys):
    """render --frames 0 / -3 (defect before: accepted or traceback)."""
    for bad in ("0", "-3"):
        assert_refused(_render(user_clip, tmp_path / "out", "--frames", bad), tmp_path, capsys, "--frames")


# -- field options ---------------------------------------------------------------------------------------


def test_field_opacity_nan_or_negative(user_clip, tmp_path, capsys):
    """--opacity nan / -1 rendered black (defect before)."""
    for bad in ("nan", "-1", "1.5"):
        assert_refused(_render(user_clip, tmp_path / "out", "--opacity", bad), tmp_path, capsys, "--opacity")


def test_field_scale_px_bad(user_clip, tmp_path, capsys):
    """--scale-px 0 / inf (defect before: silent black or huge splats)."""
    for bad in ("0", "inf"):
        assert_refused(
            _render(user_clip, tmp_path / "out", "--scale-px", bad), tmp_path, capsys, "--scale-px"
        )


def test_field_no_valid_depth_names_no_dolly_zoom(user_clip, tmp_path, capsys):
    """All-invalid depth with an arcball said "dolly zoom" (defect before)."""
    np.save(tmp_path / "zero.npy", np.zeros((9, 48, 64), np.float32))
    argv = ["render", user_clip / "clip.mp4", "--depth", tmp_path / "zero.npy", "-t", "arcball:left"]
    line = assert_refused([*argv, "--out", tmp_path / "out"], tmp_path, capsys, "zero.npy", "no valid")
    assert "dolly" not in line


def test_field_tracks_without_file(user_clip, tmp_path, capsys):
    """--field-from tracks without --tracks (clean before)."""
    argv = _render(user_clip, tmp_path / "out", "--field-from", "tracks")
    assert_refused(argv, tmp_path, capsys, "--tracks")


def test_field_trajectory_unknown(user_clip, tmp_path, capsys):
    """An unknown preset and a malformed trajectory.json (clean before)."""
    (tmp_path / "t.json").write_text("{not json")
    for bad in ("spiral:9", str(tmp_path / "t.json")):
        argv = ["render", user_clip / "clip.mp4", "--depth", user_clip / "depth.npy", "-t", bad]
        assert_refused([*argv, "--out", tmp_path / "out"], tmp_path, capsys)


def test_field_depth_wrong_shape(user_clip, tmp_path, capsys):
    """Depth of another frame count (clean before)."""
    np.save(tmp_path / "d.npy", np.ones((3, 48, 64), np.float32))
    argv = ["render", user_clip / "clip.mp4", "--depth", tmp_path / "d.npy", "-t", "static"]
    assert_refused([*argv, "--out", tmp_path / "out"], tmp_path, capsys, "d.npy")


def test_field_missing_video(tmp_path, capsys):
    """A video that does not exist (clean before)."""
    argv = ["render", tmp_path / "nope.mp4", "-t", "static", "--out", tmp_path / "out"]
    assert_refused(argv, tmp_path, capsys, "nope.mp4")


# -- generate: checked before minutes of rendering -------------------------------------------------------


def test_generate_steps_zero_before_rendering(user_clip, tmp_path, capsys):
    """generate --steps 0 was refused only after rendering every camera (defect before)."""
    argv = ["generate", user_clip / "clip.mp4", "--depth", user_clip / "depth.npy", "-t", "static"]
    argv += ["--out", tmp_path / "out", "--dit", tmp_path / "missing", "--steps", "0"]
    t0 = time.perf_counter()
    assert_refused(argv, tmp_path, capsys, "--steps")
    assert time.perf_counter() - t0 < 20


def test_generate_cuda_without_cuda(user_clip, tmp_path, capsys):
    """generate --device cuda on a machine without CUDA: traceback (defect before)."""
    import torch

    if torch.cuda.is_available():
        return
    argv = ["generate", user_clip / "clip.mp4", "--depth", user_clip / "depth.npy", "-t", "static"]
    argv += ["--out", tmp_path / "out", "--dit", tmp_path / "missing", "--device", "cuda"]
    assert_refused(argv, tmp_path, capsys, "CUDA")


def test_generate_guidance_scale_nan(user_clip, tmp_path, capsys):
    """generate --guidance-scale nan (defect before: NaN video)."""
    argv = ["generate", user_clip / "clip.mp4", "--depth", user_clip / "depth.npy", "-t", "static"]
    argv += ["--out", tmp_path / "out", "--dit", tmp_path / "missing", "--guidance-scale", "nan"]
    assert_refused(argv, tmp_path, capsys, "--guidance-scale")


# -- track ----------------------------------------------------------------------------------------------


def test_track_one_atomic_wrapper(user_clip, tmp_path, capsys):
    """track left a nested '..partial.partial.npz' (two atomic wrappers) (defect before)."""
    out = tmp_path / "t" / "tracks.npz"
    argv = ["track", user_clip / "clip.mp4", "--depth", user_clip / "depth.npy", "--method", "init"]
    code, _, err = run([*argv, "--out", out], capsys)
    assert code == 0, err
    assert sorted(p.name for p in out.parent.iterdir()) == ["tracks.npz", "tracks_vis.mp4"]


def test_track_out_under_a_file(user_clip, tmp_path, capsys):
    """track --out under a file (clean before)."""
    (tmp_path / "f").write_text("x")
    argv = ["track", user_clip / "clip.mp4", "--depth", user_clip / "depth.npy", "--method", "init"]
    assert_refused([*argv, "--out", tmp_path / "f" / "t.npz"], tmp_path, capsys, "not a folder")


# -- signals: no leftovers -------------------------------------------------------------------------------


def _render_process(user_clip, out):
    argv = [
        str(a)
        for a in _render(user_clip, out, "-t", "arcball:left", "-t", "arcball:right", "--size", "480x640")
    ]
    code = "import sys; from gsdit.cli import main; main(sys.argv[1:])"
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    return subprocess.Popen([sys.executable, "-c", code, *argv], env=env, stderr=subprocess.PIPE)


def _wait_for_partial(parent: Path, proc, timeout=120.0):
    t0 = time.perf_counter()
    while time.perf_counter() - t0 < timeout:
        if any(".partial" in p.name for p in parent.iterdir()):
            return True
        if proc.poll() is not None:
            return False
        time.sleep(0.05)
    return False


def test_signal_sigterm_leaves_no_partial(user_clip, tmp_path):
    """SIGTERM mid-render left a .partial folder (defect before)."""
    proc = _render_process(user_clip, tmp_path / "out")
    assert _wait_for_partial(tmp_path, proc), proc.stderr.read().decode()
    time.sleep(0.5)
    assert proc.poll() is None, "the render ended before it could be stopped"
    proc.send_signal(signal.SIGTERM)
    proc.wait(60)
    assert proc.returncode == 128 + signal.SIGTERM, proc.stderr.read().decode()
    assert snapshot(tmp_path) == {}


def test_signal_sigkill_swept_by_next_run(user_clip, tmp_path, capsys):
    """SIGKILL mid-render left a .partial folder that no later run removed (defect before)."""
    out = tmp_path / "out"
    proc = _render_process(user_clip, out)
    assert _wait_for_partial(tmp_path, proc), proc.stderr.read().decode()
    time.sleep(0.5)
    assert proc.poll() is None, "the render ended before it could be stopped"
    proc.kill()
    proc.wait(60)
    assert any(".partial" in p.name for p in tmp_path.iterdir())
    code, _, err = run(_render(user_clip, out), capsys)
    assert code == 0, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]
