"""``gsdit prepare`` without Ray: SOURCE discovery, shard members, stage options, rows, the rerun plan."""

from __future__ import annotations

import io
import json
import os
import tarfile
from pathlib import Path

import numpy as np
import pytest
from prepare_corpus import FRAMES, H, W, synthetic_clip

from gsdit.dit.pair_options import PairOptions
from gsdit.errors import InputError
from gsdit.io.video import read_video
from gsdit.prepare import PrepareConfig, StageFailure, discover, parse_stage_options, plan_run, run_local
from gsdit.prepare.engine import pack, unpack
from gsdit.prepare.records import done_path, write_failure
from gsdit.prepare.sources import expand_braces


def _shard(path: Path, members: dict[str, bytes]) -> Path:
    with tarfile.open(path, "w") as tf:
        for name, data in members.items():
            info = tarfile.TarInfo(name)
            info.size = len(data)
            tf.addfile(info, io.BytesIO(data))
    return path


def _npy(a: np.ndarray) -> bytes:
    buf = io.BytesIO()
    np.save(buf, a)
    return buf.getvalue()


def test_discover_every_source_form(tmp_path):
    root = tmp_path / "clips"
    (root / "a").mkdir(parents=True)
    (root / "a" / "video.mp4").write_bytes(b"x")
    np.save(root / "a" / "depth.npy", np.ones((2, 2, 2), np.float32))
    (root / "a" / "caption.txt").write_text("  a cat \n")
    (root / "b.mov").write_bytes(b"x")
    np.savez(root / "b.depth.npz", depth=np.ones((2, 2, 2), np.float32))
    (root / "b.txt").write_text("bee")
    (root / "c" / "frames").mkdir(parents=True)
    (root / "notes.md").write_text("not a clip")
    (root / "empty").mkdir()
    items = {it["name"]: it for it in discover(root)}
    assert sorted(items) == ["a", "b", "c"]
    assert (
        items["a"]["depth"] == str((root / "a" / "depth.npy").absolute()) and items["a"]["caption"] == "a cat"
    )
    assert items["b"]["depth"].endswith("b.depth.npz") and items["b"]["caption"] == "bee"
    assert items["c"]["video"].endswith("frames") and items["c"]["depth"] is None
    assert all(Path(it["video"]).is_absolute() for it in items.values())

    assert [it["name"] for it in discover(str(root / "*.mov"))] == ["b"]

    (root / "list.jsonl").write_text(
        json.dumps({"path": "a/video.mp4", "caption": "one", "depth": "a/depth.npy"})
        + "\n\n"
        + json.dumps({"path": str(root / "b.mov"), "name": "bee"})
        + "\n"
    )
    m = discover(root / "list.jsonl")
    assert [(it["name"], it["caption"]) for it in m] == [("a", "one"), ("bee", "")]
    assert m[0]["depth"] == str(root / "a" / "depth.npy") and m[1]["depth"] is None
    (root / "list.csv").write_text('path,caption,depth\na/video.mp4,"one, two",\nb.mov,,b.depth.npz\n')
    c = discover(root / "list.csv")
    assert [(it["name"], it["caption"], it["depth"] is None) for it in c] == [
        ("a", "one, two", True),
        ("b", "", False),
    ]

    shards = tmp_path / "shards"
    shards.mkdir()
    depth = np.arange(8, dtype=np.float32).reshape(2, 2, 2)
    _shard(
        shards / "s-0.tar", {"k0.mp4": b"v0", "k0.depth.npy": _npy(depth), "k0.txt": b"zero", "k1.mp4": b"v1"}
    )
    _shard(
        shards / "s-1.tar", {"sub/k2.mp4": b"v2", "sub/k2.json": b'{"caption": "two"}', "k3.depth.npy": b"d"}
    )
    assert expand_braces(str(shards / "s-{0..1}.tar")) == [str(shards / "s-0.tar"), str(shards / "s-1.tar")]
    for src in (shards, str(shards / "s-{0..1}.tar"), str(shards / "*.tar")):
        t = {it["name"]: it for it in discover(src)}
        assert sorted(t) == ["k0", "k1", "sub_k2"]  # k3 has no video
        assert (t["k0"]["caption"], t["k1"]["caption"], t["sub_k2"]["caption"]) == ("zero", "", "two")
        assert t["k0"]["depth"] == "k0.depth.npy" and t["k1"]["depth"] is None
    # the recorded offset points at the member's bytes
    off, size = t["k0"]["members"]["depth"]
    with open(t["k0"]["tar"], "rb") as f:
        f.seek(off)
        assert np.array_equal(np.load(io.BytesIO(f.read(size)), allow_pickle=False), depth)


def test_discover_refuses_corpus_level_problems(tmp_path):
    (tmp_path / "x" / "video.mp4").parent.mkdir()
    (tmp_path / "x" / "video.mp4").write_bytes(b"x")
    (tmp_path / "x.mp4").write_bytes(b"x")
    with pytest.raises(InputError, match="two clips named 'x'"):
        discover(tmp_path)
    (tmp_path / "m.jsonl").write_text('{"path": "x.mp4"}\n{"caption": "no path"}\n')
    with pytest.raises(InputError, match="line 2: no 'path'"):
        discover(tmp_path / "m.jsonl")
    (tmp_path / "bad.tar").write_bytes(b"not a tar file at all" * 40)
    with pytest.raises(InputError, match="cannot read shard"):
        discover(tmp_path / "bad.tar")


def test_shard_clip_makes_the_folder_clips_pair(tmp_path):
    """The same clip from a folder and from a WebDataset shard gives the same pair (lossless files)."""
    folder = tmp_path / "src" / "scene"
    synthetic_clip(folder, 500, caption="a room")
    _shard(
        tmp_path / "s.tar",
        {
            "pre.txt": b"unrelated",
            "scene.mp4": (folder / "video.mp4").read_bytes(),
            "scene.depth.npy": (folder / "depth.npy").read_bytes(),
            "scene.txt": b"a room",
        },
    )
    cfg = PrepareConfig(PairOptions(frames=FRAMES, size=f"{H}x{W}"))
    [from_folder] = discover(tmp_path / "src")
    [from_shard] = discover(tmp_path / "s.tar")
    rec_a = run_local(from_folder, cfg, tmp_path / "a")
    rec_b = run_local(from_shard, cfg, tmp_path / "b")
    assert rec_b["source"] == f"{tmp_path / 's.tar'}:scene.mp4" and (
        rec_a["depth_from"],
        rec_b["depth_from"],
    ) == ("depth.npy", "scene.depth.npy")
    for f in ("video.mp4", "guidance.mp4"):
        a, _ = read_video(tmp_path / "a" / "scene" / f)
        b, _ = read_video(tmp_path / "b" / "scene" / f)
        assert a.shape == (FRAMES, H, W, 3) and np.array_equal(a, b)
    assert (tmp_path / "b" / "scene" / "caption.txt").read_text() == "a room\n"

    # the rerun plan of that output: done while key, inputs and files are unchanged
    key = cfg.key()
    out = tmp_path / "a"
    assert [it["name"] for it in plan_run([from_folder], out, key).done] == ["scene"]
    assert plan_run([from_folder], out, cfg.with_(crf=1).key()).todo == [from_folder]
    assert plan_run([from_folder], out, cfg.with_(pair=PairOptions(frames=FRAMES, size=f"{H}x{W}",
                    drop_occluded=True)).key()).todo == [from_folder]  # fmt: skip
    # settings only prepare has are recorded in pair.json when they are not gsdit dit pairs' own
    assert cfg.extra_record() == {} and cfg.with_(crf=0).extra_record() == {"prepare": {"crf": 0}}
    assert json.loads((out / "scene" / "pair.json").read_text())["options"]["frames"] == FRAMES
    assert plan_run([{**from_folder, "inputs": "changed"}], out, key).todo
    (out / "scene" / "guidance.mp4").rename(out / "guidance.mp4")
    assert plan_run([from_folder], out, key).todo == [from_folder]  # the pair is incomplete
    done_path(out, "scene").unlink()
    write_failure(out, from_folder, "track", "why", key)
    assert plan_run([from_folder], out, key).failed == [from_folder]
    assert plan_run([from_folder], out, key, retry_failed=True).todo == [from_folder]
    os.utime(folder / "depth.npy", ns=(1, 1))  # the user replaced the file: tried again
    [touched] = discover(tmp_path / "src")
    assert plan_run([touched], out, key).todo == [touched]


def test_stage_failures_and_rows(tmp_path):
    """A bad clip fails in its stage with a one-line reason; rows carry a state's arrays exactly."""
    folder = tmp_path / "src" / "short"
    synthetic_clip(folder, 501)
    [item] = discover(tmp_path / "src")
    with pytest.raises(StageFailure) as e:
        run_local(item, PrepareConfig(PairOptions(frames=17, size=f"{H}x{W}")), tmp_path / "out")
    assert e.value.stage == "decode" and "has 9 frames, GS-DiT pairs need 17" in e.value.reason
    with pytest.raises(StageFailure) as e:
        cfg = PrepareConfig(PairOptions(frames=9, size=f"{H}x{W}"))
        run_local({**item, "depth": str(tmp_path / "gone.npy")}, cfg, tmp_path)
    assert e.value.stage == "depth" and "gone.npy" in e.value.reason
    assert not (tmp_path / "out").exists()

    rng = np.random.default_rng(0)
    arrays = {
        "frames": rng.integers(0, 256, (2, 3, 4, 3), dtype=np.uint8),
        "K": rng.normal(size=(3, 3)),
        "tracks_visible": rng.random((2, 3, 4)) > 0.5,
    }
    state = {"item": item, "meta": {"name": "short", "times": {"decode": 0.5}}, "arrays": arrays}
    back = unpack(pack(state))
    assert back["item"] == item and back["meta"] == state["meta"]
    for k, v in arrays.items():
        assert back["arrays"][k].dtype == v.dtype and np.array_equal(back["arrays"][k], v)


def test_stage_options():
    res = parse_stage_options(["track:gpus=1,workers=4", "depth:gpus=0.5,batch=8,cpus=2"])
    assert (res["track"].gpus, res["track"].workers, res["track"].batch) == (1.0, 4, 1)
    assert (res["depth"].gpus, res["depth"].batch, res["depth"].cpus, res["depth"].threads()) == (
        0.5,
        8,
        2.0,
        2,
    )
    assert res["decode"].gpus == 0.0 and res["render"].workers is None
    auto = parse_stage_options([])["track"]
    assert auto.gpus == "auto" and auto.resolved(4.0).gpus == 1.0 and auto.resolved(0.0).gpus == 0.0
