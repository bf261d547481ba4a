"""``gsdit prepare`` on Ray Data, end to end: fault isolation, identity with the single-process path
(``gsdit dit pairs --clips``' build_clip_pair), resume.

Two tests, each a few Ray Data runs over 9-frame 32×48 clips (D3D-PT on the CPU is the slow stage). The
resume test runs the CLI in subprocesses (each starts its own embedded Ray) and kills the first one; it
comes first so that the module's in-process Ray (``ray_local``) is not running beside them.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from cli_run import run
from harness import snapshot
from paths import REPO
from prepare_corpus import ARGS, FRAMES, H, W, seven_clips, synthetic_clip

from gsdit.dit.pair_files import PAIR_FILES, read_coverage
from gsdit.dit.pair_options import PairOptions
from gsdit.dit.pairs import build_clip_pair
from gsdit.io.video import read_video
from gsdit.prepare.stages import torch_threads

pytestmark = pytest.mark.slow


def _done_records(out: Path) -> dict[str, dict]:
    folder = out / ".prepare" / "done"
    files = [p for p in folder.glob("*.json") if not p.name.startswith(".")] if folder.is_dir() else []
    return {p.stem: {**json.loads(p.read_text()), "mtime_ns": p.stat().st_mtime_ns} for p in files}


def _descendants(pid: int) -> list[tuple[int, str]]:
    """(pid, start time) of every process below ``pid`` (the Ray processes a driver started)."""
    children: dict[int, list[int]] = {}
    start: dict[int, str] = {}
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            fields = (d / "stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        children.setdefault(int(fields[1]), []).append(int(d.name))
        start[int(d.name)] = fields[19]
    out, todo = [], [pid]
    while todo:
        for c in children.get(todo.pop(), []):
            out.append((c, start[c]))
            todo.append(c)
    return out


def _end(procs: list[tuple[int, str]], grace_s: float = 10.0) -> None:
    """SIGKILL those of ``procs`` (started by this test) still running after ``grace_s``, by pid."""

    def alive(pid, st):
        try:
            return (Path("/proc") / str(pid) / "stat").read_text().rsplit(")", 1)[1].split()[19] == st
        except OSError:
            return False

    t0 = time.perf_counter()
    while any(alive(*p) for p in procs) and time.perf_counter() - t0 < grace_s:
        time.sleep(0.5)
    for pid, st in procs:
        if alive(pid, st):
            os.kill(pid, signal.SIGKILL)


def _cli(*argv) -> list[str]:
    return [sys.executable, "-c", "from gsdit.cli import main; main()", *map(str, argv)]


def _env() -> dict:
    return {**os.environ, "PYTHONPATH": str(REPO), "HF_HUB_OFFLINE": "1"}


def test_prepare_resumes_after_sigkill(tmp_path):
    """SIGKILL of the driver after its first done record; the rerun finishes the rest without redoing a
    done clip (their records untouched), leaves nothing half-written; a third run does nothing, says so."""
    src = tmp_path / "src"
    names = [f"clip{i}" for i in range(5)]
    rows = []
    for i, name in enumerate(names):
        synthetic_clip(src / name, 400 + i)
        rows.append({"path": f"{name}/video.mp4", "depth": f"{name}/depth.npy", "caption": f"clip {i}"})
    manifest = src / "clips.jsonl"
    manifest.write_text("".join(json.dumps(r) + "\n" for r in rows))
    out = tmp_path / "out"
    argv = _cli("prepare", manifest, "--out", out, *ARGS, "--num-cpus", "2")

    log1 = (tmp_path / "run1.log").open("w")
    proc = subprocess.Popen(argv, env=_env(), stdout=log1, stderr=subprocess.STDOUT)
    t0 = time.perf_counter()
    while not _done_records(out) and proc.poll() is None and time.perf_counter() - t0 < 400:
        time.sleep(0.1)
    ray_procs = _descendants(proc.pid)
    assert proc.poll() is None, (tmp_path / "run1.log").read_text()[-3000:]
    proc.send_signal(signal.SIGKILL)
    proc.wait(30)
    _end(ray_procs)
    before = _done_records(out)
    assert 1 <= len(before) < len(names), "the first run was not cut mid-run"

    run2 = subprocess.run(argv, env=_env(), capture_output=True, text=True, timeout=600)
    assert run2.returncode == 0, run2.stderr[-3000:]
    summary = json.loads((out / "summary.json").read_text())
    assert (summary["done"], summary["skipped"], summary["failed"]) == (
        len(names) - len(before),
        len(before),
        0,
    )
    after = _done_records(out)
    assert sorted(after) == names
    for name, rec in before.items():  # not redone: the same record, written once
        assert after[name]["finished"] == rec["finished"] and after[name]["mtime_ns"] == rec["mtime_ns"]
    leftovers = [p for p in out.rglob("*") if ".partial" in p.name or p.name.endswith(".old")]
    assert leftovers == []
    for name in names:
        video, _ = read_video(out / name / "video.mp4")
        guidance, _ = read_video(out / name / "guidance.mp4")
        assert video.shape == guidance.shape == (FRAMES, H, W, 3)
        assert sorted(p.name for p in (out / name).iterdir()) == sorted(PAIR_FILES)
    assert (out / "failures.jsonl").read_text() == ""

    tree = snapshot(tmp_path)
    run3 = subprocess.run(argv, env=_env(), capture_output=True, text=True, timeout=300)
    assert run3.returncode == 0, run3.stderr[-3000:]
    assert "nothing to do" in run3.stderr and f"{len(names)} of {len(names)} clips done before" in run3.stderr
    assert snapshot(tmp_path) == tree


def _single_process_pair(src: Path, ref: Path, opts, depth_model=None) -> Path:
    """The pair of clip folder ``src`` by ``gsdit dit pairs --clips``' own function (build_clip_pair), with
    torch on one thread as prepare's model stages run it (``--stage`` cpus=1)."""
    with torch_threads(1):
        build_clip_pair(src, ref, opts, depth_model=depth_model)
    return ref / src.name


def _assert_same_pair(a: Path, b: Path) -> None:
    """Two pair folders hold the same files, equal when decoded (≤ 1e-6), the same coverage and record; the
    files are byte-identical too (deterministic x264)."""
    assert sorted(p.name for p in a.iterdir()) == sorted(p.name for p in b.iterdir()) == sorted(PAIR_FILES)
    for f in ("video.mp4", "guidance.mp4"):
        (va, fps_a), (vb, fps_b) = read_video(a / f), read_video(b / f)
        assert va.shape == vb.shape == (FRAMES, H, W, 3) and fps_a == fps_b == 8
        assert np.abs(va.astype(np.float64) - vb.astype(np.float64)).max() <= 1e-6, (a.name, f)
    assert np.array_equal(read_coverage(a), read_coverage(b))
    assert json.loads((a / "pair.json").read_text()) == json.loads((b / "pair.json").read_text())
    for f in PAIR_FILES:
        assert (a / f).read_bytes() == (b / f).read_bytes(), (a.name, f)


def test_prepare_seven_clips_like_the_single_process_path(ray_local, tmp_path, capsys):
    """7 clips → 5 pairs, 2 failures (decode, depth shape) with reasons, exit code 1; every pair is the one
    ``gsdit dit pairs --clips`` makes of that clip (build_clip_pair, the same options): the same files,
    equal decoded, the same coverage; a rerun does nothing and says so."""
    src, out, ref = tmp_path / "src", tmp_path / "out", tmp_path / "single"
    good = seven_clips(src)
    argv = ["prepare", src, "--out", out, *ARGS]
    code, _, err = run(argv, capsys)
    assert code == 1, err

    assert sorted(p.name for p in out.iterdir() if p.is_dir() and not p.name.startswith(".")) == good
    failures = {f["clip"]: f for f in map(json.loads, (out / "failures.jsonl").read_text().splitlines())}
    assert sorted(failures) == ["bad-depth", "corrupt"]
    assert failures["corrupt"]["stage"] == "decode" and "cannot decode" in failures["corrupt"]["reason"]
    assert failures["bad-depth"]["stage"] == "depth"
    assert "(9, 40, 40)" in failures["bad-depth"]["reason"] and "9x32x48" in failures["bad-depth"]["reason"]
    summary = json.loads((out / "summary.json").read_text())
    assert (summary["total"], summary["done"], summary["skipped"], summary["failed"]) == (7, 5, 0, 2)
    assert summary["stages"]["track"]["clips"] == 5 and summary["stages"]["render"]["clips"] == 5

    opts = PairOptions(frames=FRAMES, size=f"{H}x{W}")
    for name in good:
        _assert_same_pair(out / name, _single_process_pair(src / name, ref, opts))
        source, _ = read_video(src / name / "video.mp4")
        video, guidance = read_video(out / name / "video.mp4")[0], read_video(out / name / "guidance.mp4")[0]
        assert np.abs(video.astype(float) - source).mean() < 8  # the clip, re-encoded once
        assert np.abs(guidance[0].astype(float) - video[0]).mean() < 5  # frame 0's field re-renders frame 0
        assert np.abs(guidance[1:].astype(float) - video[1:]).mean() > 5  # later frames: carried along tracks
        assert (out / name / "caption.txt").read_text() == f"synthetic scene {good.index(name)}\n"
        record = json.loads((out / name / "pair.json").read_text())
        assert record["field"] == {**record["field"], "references": [0], "tracks": "d3dpt"}
        assert record["depth"]["source"] == "depth.npy" and "prepare" not in record

    tree = snapshot(out)
    code, _, err = run(argv, capsys)
    assert code == 1 and "nothing to do: 5 of 7 clips done before, 2 failed before" in err, err
    assert snapshot(out) == tree


def test_prepare_depth_model_actor_like_the_single_process_path(ray_local, tmp_path, capsys):
    """Clips without depth files get depth from the depth model's actor pool (batched, 2 clips a call):
    the pairs are build_clip_pair's with the same model (the same files); the records say where depth came
    from; --cache then encodes the pairs (tiny random VAE and T5) into a latent cache."""
    from prepare_corpus import tiny_depth_model

    from gsdit.depth import DepthModel
    from gsdit.dit.data import read_manifest
    from gsdit.dit.tiny import TinySpec, save_tiny_base

    model_dir = tiny_depth_model(tmp_path / "tiny-da")
    src, out, ref = tmp_path / "src", tmp_path / "out", tmp_path / "single"
    for i in range(2):
        synthetic_clip(src / f"nodepth{i}", 600 + i)
        (src / f"nodepth{i}" / "depth.npy").unlink()
    argv = [
        "prepare",
        src,
        "--out",
        out,
        *ARGS,
        "--depth",
        model_dir,
        "--stage",
        "depth:batch=2",
        "--cache",
        tmp_path / "cache",
        "--cache-model",
        save_tiny_base(tmp_path / "tiny-base", TinySpec(num_layers=1)),
    ]
    code, _, err = run(argv, capsys)
    assert code == 0, err
    manifest = read_manifest(tmp_path / "cache")
    assert [s["name"] for s in manifest["samples"]] == ["nodepth0", "nodepth1"] and manifest[
        "latent_frames"
    ] == 3
    model = DepthModel.from_pretrained(model_dir)
    opts = PairOptions(frames=FRAMES, size=f"{H}x{W}", depth=str(model_dir))
    for name in ("nodepth0", "nodepth1"):
        _assert_same_pair(out / name, _single_process_pair(src / name, ref, opts, depth_model=model))
        record = json.loads((out / name / "pair.json").read_text())
        done = json.loads((out / ".prepare" / "done" / f"{name}.json").read_text())
        assert record["depth"]["source"] == done["depth_from"] == f"model {model.name}"
