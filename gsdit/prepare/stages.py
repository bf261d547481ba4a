"""The per-clip stages of ``gsdit prepare``: the steps of :mod:`gsdit.dit.pair_steps`, the very functions
:func:`gsdit.dit.pairs.build_clip_pair` (``gsdit dit pairs --clips``) runs, one stage each.

A clip's *state* is a plain dict, the same with and without Ray (:func:`to_state` / :func:`from_state` turn
it into the steps' :class:`~gsdit.dit.pair_steps.PairClip` and back)::

    {"item":   the clip's item (gsdit.prepare.sources: name, video, depth, poses, caption, tar, ...),
     "meta":   JSON-able: name, caption, fps, clip_meta (load_clip's meta: frame indices, geometry, ...),
               times {stage: seconds}, depth_from, tracks_from, record (pair.json, after render),
     "arrays": numpy arrays, by stage (T frames of H×W):
               decode  → frames [T,H,W,3] uint8, K [3,3] float64, c2w [T,4,4] float64 (posed clips only)
               depth   → depth [T,H,W] float32 metres, depth_completed [T,H,W] bool (when completed)
               track   → tracks_xy [T,H,W,2] float32 px, tracks_depth [T,H,W] float32 m,
                         tracks_visible [T,H,W] bool (dense tracks of every pixel of frame 0)
               render  → guidance_rgb [T,H,W,3] float32 in [0,1], guidance_alpha [T,H,W] float32,
                         guidance_depth [T,H,W] float32 (depth and tracks are dropped)}

Stages, in order (each raises on a bad clip; :func:`run_stage` turns that into a :class:`StageFailure`):

======  =========================  ================================================================
stage   function                   step of :mod:`gsdit.dit.pair_steps`
======  =========================  ================================================================
decode  :func:`decode`             ``decode_pair_clip`` (first ``frames`` frames at ``size``), poses
depth   :func:`depth_from_files`,  ``add_depth_file`` (the clip's depth file, completed), else
        :func:`depth_from_model`   ``add_model_depth`` (the depth model of ``--depth``)
track   :func:`track`              ``track_frame0``: frame 0's dense tracks from ``--tracker``
field   :func:`field`              ``pair_field``: frame 0 as the only reference of the field
render  :func:`render`             ``render_pair`` + ``pair_record``
write   :func:`write`              ``write_clip_pair``: ``OUT/NAME/{video.mp4, guidance.mp4,
                                   caption.txt, coverage.npz, pair.json}`` (atomically), then the
                                   done record
======  =========================  ================================================================

:func:`run_local` runs them in sequence in this process (the Ray engine, :mod:`gsdit.prepare.engine`, runs
exactly these functions, one Ray Data step each).
"""

from __future__ import annotations

import contextlib
import os
import tempfile
import time
from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path

from gsdit.core.tracks import Tracks
from gsdit.dit.pair_steps import (
    PairClip,
    PairField,
    add_depth_file,
    add_model_depth,
    decode_pair_clip,
    pair_field,
    pair_record,
    render_pair,
    track_frame0,
    write_clip_pair,
)
from gsdit.dit.pair_steps import needs_depth_model as pair_needs_depth_model
from gsdit.errors import InputError
from gsdit.field import RenderedVideo
from gsdit.io.clip import Clip
from gsdit.pipeline.source import with_poses
from gsdit.prepare.config import PrepareConfig, StageResources, default_resources
from gsdit.prepare.records import clear_failure, write_done

__all__ = [
    "StageFailure",
    "run_stage",
    "run_decode",
    "decode",
    "depth_from_files",
    "depth_from_model",
    "track",
    "field",
    "render",
    "write",
    "load_depth_model",
    "load_tracker",
    "needs_depth_model",
    "from_state",
    "to_state",
    "run_local",
]


class StageFailure(Exception):
    """A clip that failed in ``stage`` for ``reason`` (one line): a line of failures.jsonl."""

    def __init__(self, stage: str, reason: str) -> None:
        super().__init__(f"{stage}: {reason}")
        self.stage, self.reason = stage, reason


def one_line(e: BaseException, limit: int = 400) -> str:
    """An exception as one line: the message of bad input, ``Type: message`` for anything else."""
    text = str(e).strip().splitlines()[0] if str(e).strip() else ""
    if not isinstance(e, InputError):
        text = f"{type(e).__name__}: {text}" if text else type(e).__name__
    return text if len(text) <= limit else text[: limit - 1] + "…"


def run_stage(stage: str, fn, state: dict, *args, **kwargs):
    """``fn(state, *args)``, timed into ``state["meta"]["times"][stage]`` (added up: depth has two parts);
    any exception becomes :class:`StageFailure` (``stage``, one-line reason)."""
    t0 = time.perf_counter()
    try:
        out = fn(state, *args, **kwargs)
    except Exception as e:
        raise StageFailure(stage, one_line(e)) from e
    times = state["meta"].setdefault("times", {})
    times[stage] = times.get(stage, 0.0) + time.perf_counter() - t0
    return out


def run_decode(item: dict, cfg: PrepareConfig) -> dict:
    """:func:`decode` timed into the new state's ``times``; a bad clip becomes a :class:`StageFailure`."""
    t0 = time.perf_counter()
    try:
        state = decode(item, cfg)
    except Exception as e:
        raise StageFailure("decode", one_line(e)) from e
    state["meta"]["times"]["decode"] = time.perf_counter() - t0
    return state


@contextlib.contextmanager
def torch_threads(n: int | None) -> Iterator[None]:
    """Torch on ``n`` threads inside the block (a stage's CPUs: results do not depend on the machine)."""
    if n is None:
        yield
        return
    import torch

    old = torch.get_num_threads()
    torch.set_num_threads(int(n))
    try:
        yield
    finally:
        torch.set_num_threads(old)


# ---------------------------------------------------------------------------------------------- inputs
def _read_member(item: dict, role: str) -> bytes:
    """The bytes of a shard member: read at its recorded offset (plain tar), else through tarfile."""
    shard, member = item["tar"], item[role]
    offset, size = (item.get("members") or {}).get(role, (None, None))
    if offset is not None and shard.endswith(".tar"):
        with open(shard, "rb") as f:
            f.seek(int(offset))
            data = f.read(int(size))
        if len(data) == int(size):
            return data
    import tarfile

    with tarfile.open(shard, "r:*") as tf:
        f = tf.extractfile(member)
        if f is None:
            raise InputError(f"shard {Path(shard).name}: {member} is not a file")
        return f.read()


@contextlib.contextmanager
def local_input(item: dict, role: str) -> Iterator[Path | None]:
    """A local path for the item's ``role`` (video, depth, poses): the file itself, or a shard member
    copied into a temporary folder (removed afterwards); None when the item has none."""
    value = item.get(role)
    if value is None:
        yield None
        return
    if item.get("tar") is None:
        yield Path(value)
        return
    with tempfile.TemporaryDirectory(prefix="gsdit-prepare-") as d:
        path = Path(d) / Path(value).name  # the member's own name: errors name it
        try:
            path.write_bytes(_read_member(item, role))
        except OSError as e:
            raise InputError(f"cannot read {value} from shard {item['tar']}: {e.strerror or e}") from None
        yield path


# ---------------------------------------------------------------------------------------------- state
def from_state(state: dict) -> PairClip:
    """The state as the pair steps' :class:`~gsdit.dit.pair_steps.PairClip` (clip, caption, tracks)."""
    a, m = state["arrays"], state["meta"]
    clip = Clip(
        frames=a["frames"],
        fps=float(m["fps"]),
        K=a["K"],
        c2w=a.get("c2w"),
        depth=a.get("depth"),
        depth_completed=a.get("depth_completed"),
        name=m["name"],
        meta=dict(m["clip_meta"]),
    )
    tracks = None
    if "tracks_xy" in a:
        tracks = Tracks(xy=a["tracks_xy"], depth=a["tracks_depth"], visible=a["tracks_visible"], K=a["K"])
    return PairClip(clip, m["caption"], tracks, m.get("tracks_from"), m.get("depth_from"))


def to_state(state: dict, pc: PairClip, drop: tuple[str, ...] = (), **arrays) -> dict:
    """``state`` with the arrays and provenance of ``pc`` (and ``arrays``), without those in ``drop``."""
    c = pc.clip
    got = {"frames": c.frames, "K": c.K}
    for name, value in (("c2w", c.c2w), ("depth", c.depth), ("depth_completed", c.depth_completed)):
        if value is not None:
            got[name] = value
    if pc.tracks is not None:
        got.update(tracks_xy=pc.tracks.xy, tracks_depth=pc.tracks.depth, tracks_visible=pc.tracks.visible)
    got.update(arrays)
    meta = {**state["meta"], "depth_from": pc.depth_from, "tracks_from": pc.tracks_from}
    return {"item": state["item"], "meta": meta, "arrays": {k: v for k, v in got.items() if k not in drop}}


# ---------------------------------------------------------------------------------------------- stages
def decode(item: dict, cfg: PrepareConfig) -> dict:
    """item → state with ``frames``, ``K`` (and ``c2w``): the clip's first ``frames`` frames."""
    with local_input(item, "video") as video:
        if not video.exists():
            raise InputError(f"video {video} does not exist")
        pc = decode_pair_clip(video, cfg.pair, item["name"], item.get("caption") or "", cfg.resize_mode)
    with local_input(item, "poses") as poses:
        pc = replace(pc, clip=with_poses(pc.clip, poses))
    clip_meta = dict(pc.clip.meta)
    if item.get("tar"):
        clip_meta["source"] = f"{item['tar']}:{item['video']}"
    meta = {"name": item["name"], "caption": pc.caption, "fps": float(pc.clip.fps), "clip_meta": clip_meta}
    return to_state({"item": item, "meta": {**meta, "times": {}}}, pc)


def depth_from_files(state: dict, cfg: PrepareConfig) -> dict:
    """+ ``depth`` from the clip's depth file (registered with the clip's frames), completed."""
    with local_input(state["item"], "depth") as path:
        if path is not None and not path.exists():
            raise InputError(f"depth file {path} does not exist")
        pc = add_depth_file(from_state(state), cfg.pair, path)
    return to_state(state, pc)


def needs_depth_model(state_or_item: dict) -> bool:
    """Whether a clip (its item, or a state after :func:`depth_from_files`) still needs the depth model."""
    if "arrays" in state_or_item:
        return pair_needs_depth_model(from_state(state_or_item))
    return state_or_item.get("depth") is None


def depth_from_model(state: dict, cfg: PrepareConfig, model, threads: int | None = None) -> dict:
    """+ ``depth`` from the depth model (a :class:`gsdit.depth.DepthModel`) for a clip without a file."""
    if not needs_depth_model(state):
        return state
    with torch_threads(threads):
        pc = add_model_depth(from_state(state), cfg.pair, model)
    return to_state(state, pc)


def track(state: dict, cfg: PrepareConfig, tracker: dict, threads: int | None = None) -> dict:
    """+ frame 0's dense tracks (``tracker``: the tracker's options, :func:`load_tracker`)."""
    with torch_threads(threads):
        pc = track_frame0(from_state(state), cfg.pair, **tracker)
    return to_state(state, pc)


def field(state: dict, cfg: PrepareConfig) -> PairField:
    """The pseudo 4D Gaussian field of the pair (:func:`~gsdit.dit.pair_steps.pair_field`)."""
    return pair_field(from_state(state), cfg.pair)


def render(state: dict, cfg: PrepareConfig, pf: PairField) -> dict:
    """+ the guidance render and the pair's ``pair.json`` record; depth and tracks dropped."""
    pc = from_state(state)
    video = render_pair(pf, pc, cfg.pair)
    record = pair_record(state["meta"]["name"], pc, pf, video, cfg.pair, cfg.extra_record())
    state = {**state, "meta": {**state["meta"], "record": record}}
    drop = ("depth", "depth_completed", "tracks_xy", "tracks_depth", "tracks_visible")
    return to_state(
        state, pc, drop, guidance_rgb=video.rgb, guidance_alpha=video.alpha, guidance_depth=video.depth
    )


def write(state: dict, cfg: PrepareConfig, out: str | Path, key: str | None = None) -> dict:
    """Write the pair to ``out/NAME/``, then its done record (``out/.prepare/done/NAME.json``); returns it."""
    out, m, a = Path(out), state["meta"], state["arrays"]
    t0 = time.perf_counter()
    video = RenderedVideo(rgb=a["guidance_rgb"], alpha=a["guidance_alpha"], depth=a["guidance_depth"])
    write_clip_pair(out, m["name"], from_state(state), video, m["record"], crf=cfg.crf)
    times = {**m.get("times", {}), "write": time.perf_counter() - t0}
    record = {
        "clip": m["name"],
        "key": key if key is not None else cfg.key(),
        "inputs": state["item"].get("inputs"),
        "source": m["clip_meta"].get("source"),
        "frames": int(a["frames"].shape[0]),
        "size": [int(a["frames"].shape[1]), int(a["frames"].shape[2])],
        "depth_from": m.get("depth_from"),
        "times": {k: round(v, 4) for k, v in times.items()},
        "finished": time.time(),
        "pid": os.getpid(),
    }
    write_done(out, m["name"], record)
    clear_failure(out, m["name"])
    return record


# ---------------------------------------------------------------------------------------------- models
def load_depth_model(cfg: PrepareConfig, device: str = "cpu"):
    """The depth model of ``cfg`` (``--depth``: a transformers model folder or hub id) on ``device``."""
    from gsdit.dit.pairs import load_pair_depth_model

    return load_pair_depth_model(cfg.pair, device=device)


def load_tracker(cfg: PrepareConfig, device: str = "cpu") -> dict:
    """The options of ``--tracker`` on ``device`` (for :func:`track`): D3D-PT's weights (``cfg.weights``,
    default the shipped ones) and CoTracker3 initialisation are loaded here once (cached for every clip)."""
    options = cfg.tracker_options()
    if cfg.pair.tracker != "d3dpt":
        return options
    from gsdit.tracking.predictor import D3DPTPredictor

    init = {k: v for k, v in options.items() if k != "weights"}
    pred = D3DPTPredictor.from_pretrained(cfg.weights, device=device, **init)
    if pred.cotracker is not None:
        options["init_weights"] = pred.cotracker  # the loaded network, not the checkpoint again per clip
    return {**options, "device": device}


# ---------------------------------------------------------------------------------------------- local
def run_local(
    item: dict,
    cfg: PrepareConfig,
    out: str | Path,
    *,
    key: str | None = None,
    depth_model=None,
    tracker=None,
    resources: dict[str, StageResources] | None = None,
) -> dict:
    """Every stage of one clip in this process, in order; returns its done record (the pair is in
    ``out/NAME``) or raises :class:`StageFailure`. Models are loaded on the CPU when not given; torch runs
    on each stage's CPUs (``resources``, default one thread) exactly as the Ray engine runs it."""
    res = resources or default_resources()
    state = run_decode(item, cfg)
    state = run_stage("depth", depth_from_files, state, cfg)
    if needs_depth_model(state):
        if depth_model is None:
            depth_model = load_depth_model(cfg)
        state = run_stage("depth", depth_from_model, state, cfg, depth_model, res["depth"].threads())
    if tracker is None:
        tracker = load_tracker(cfg)
    state = run_stage("track", track, state, cfg, tracker, res["track"].threads())
    fld = run_stage("field", field, state, cfg)
    state = run_stage("render", render, state, cfg, fld)
    return run_stage("write", write, state, cfg, out, key)
