"""The per-clip stages of ``gsdit prepare``: thin functions over the pipeline's own loaders and builders.

A clip's *state* is a plain dict, the same with and without Ray::

    {"item":   the clip's item (gsdit.prepare.sources: name, video, depth, poses, caption, tar, ...),
     "meta":   JSON-able: name, caption, fps, clip_meta (load_clip's meta: frame indices, geometry, ...),
               times {stage: seconds}, depth_from ("file" | model name),
     "arrays": numpy arrays, by stage (T frames of H×W):
               decode  → frames [T,H,W,3] uint8, K [3,3] float64, c2w [T,4,4] float64 (posed clips only)
               depth   → depth [T,H,W] float32 metres, depth_completed [T,H,W] bool
               track   → tracks_xy [T,H,W,2] float32 px, tracks_depth [T,H,W] float32 m,
                         tracks_visible [T,H,W] bool (dense D3D-PT tracks of every pixel of frame 0)
               render  → guidance [T,H,W,3] uint8 (depth and tracks are dropped: the pair needs neither)}

Stages, in order (each raises on a bad clip; :func:`run_stage` turns that into a :class:`StageFailure`):

======  =========================  ================================================================
stage   function                   what
======  =========================  ================================================================
decode  :func:`decode`             ``load_clip`` (first ``frames`` frames, resize/crop to ``size``,
                                   default K) + poses; exactly ``frames`` frames are required
depth   :func:`depth_from_files`,  the clip's depth file registered with its frames, else the depth
        :func:`depth_from_model`   model; completed (``gsdit.pipeline.source.with_depth``)
track   :func:`track`              D3D-PT dense 3D tracks of frame 0 (``D3DPTPredictor.track``)
field   :func:`field`              ``gsdit.field.from_tracks``: the pseudo 4D Gaussian field
render  :func:`render`             the field along the clip's own cameras (``render_pair_guidance``)
write   :func:`write`              the pair ``OUT/NAME/{video.mp4, guidance.mp4, caption.txt}``
                                   (atomically), then the done record
======  =========================  ================================================================

:func:`run_local` runs them in sequence in this process: the single-process reference of the Ray engine
(:mod:`gsdit.prepare.engine` runs exactly these functions, one Ray Data step each).
"""

from __future__ import annotations

import contextlib
import os
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from gsdit.core.tracks import Tracks
from gsdit.dit.checks import check_size
from gsdit.errors import InputError
from gsdit.io.atomic import atomic_dir
from gsdit.io.clip import Clip
from gsdit.io.video import load_clip, write_video
from gsdit.pipeline.options import DepthOptions
from gsdit.pipeline.source import with_depth, with_poses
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
    "write_pair",
    "load_depth_model",
    "load_tracker",
    "needs_depth_model",
    "to_clip",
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
def to_clip(state: dict) -> Clip:
    """The state as a checked :class:`~gsdit.io.clip.Clip` (frames, K, poses, depth where present)."""
    a, m = state["arrays"], state["meta"]
    return Clip(
        frames=a["frames"],
        fps=float(m["fps"]),
        K=a["K"],
        c2w=a.get("c2w"),
        depth=a.get("depth"),
        depth_completed=a.get("depth_completed"),
        name=m["name"],
        meta=dict(m["clip_meta"]),
    )


def _with_arrays(state: dict, drop: tuple[str, ...] = (), **arrays) -> dict:
    kept = {k: v for k, v in state["arrays"].items() if k not in drop}
    return {"item": state["item"], "meta": state["meta"], "arrays": {**kept, **arrays}}


# ---------------------------------------------------------------------------------------------- stages
def decode(item: dict, cfg: PrepareConfig) -> dict:
    """item → state with ``frames``, ``K`` (and ``c2w``): the clip's first ``cfg.frames`` frames."""
    with local_input(item, "video") as video:
        if not video.exists():
            raise InputError(f"video {video} does not exist")
        clip = load_clip(
            video, max_frames=cfg.frames, size=cfg.size, resize_mode=cfg.resize_mode, name=item["name"]
        )
    if clip.num_frames != cfg.frames:
        raise InputError(
            f"{item['name']}: has {clip.num_frames} frames, the pairs need {cfg.frames} (--frames)"
        )
    if cfg.size is None:
        check_size(clip.height, clip.width, f"{item['name']}: frame size (pass --size)")
    with local_input(item, "poses") as poses:
        clip = with_poses(clip, poses)
    clip_meta = dict(clip.meta)
    if item.get("tar"):
        clip_meta["source"] = f"{item['tar']}:{item['video']}"
    arrays = {"frames": clip.frames, "K": clip.K}
    if clip.c2w is not None:
        arrays["c2w"] = clip.c2w
    meta = {
        "name": item["name"],
        "caption": item.get("caption") or "",
        "fps": float(clip.fps),
        "clip_meta": clip_meta,
        "times": {},
    }
    return {"item": item, "meta": meta, "arrays": arrays}


def _depth_options(cfg: PrepareConfig, depth: str | None) -> DepthOptions:
    return DepthOptions(depth=depth, median_depth=cfg.median_depth, complete_depth=cfg.complete_depth)


def _set_depth(state: dict, clip: Clip, source: str) -> dict:
    completed = clip.depth_completed
    if completed is None:
        completed = np.zeros(clip.depth.shape, bool)
    state["meta"]["depth_from"] = source
    return _with_arrays(state, depth=clip.depth, depth_completed=completed)


def depth_from_files(state: dict, cfg: PrepareConfig) -> dict:
    """+ ``depth`` from the clip's depth file (registered with the clip's frames); unchanged without one."""
    with local_input(state["item"], "depth") as path:
        if path is None:
            return state
        if not path.exists():
            raise InputError(f"depth file {path} does not exist")
        clip = with_depth(to_clip(state), _depth_options(cfg, str(path)), progress=False)
    return _set_depth(state, clip, "file")


def needs_depth_model(state_or_item: dict) -> bool:
    """Whether a clip (its item, or a state after :func:`depth_from_files`) still needs the depth model."""
    if "arrays" in state_or_item:
        return "depth" not in state_or_item["arrays"]
    return state_or_item.get("depth") is None


def depth_from_model(state: dict, cfg: PrepareConfig, model, threads: int | None = None) -> dict:
    """+ ``depth`` from the depth model (a :class:`gsdit.depth.DepthModel`) for a clip without a file."""
    if not needs_depth_model(state):
        return state
    with torch_threads(threads):
        clip = with_depth(to_clip(state), _depth_options(cfg, None), progress=False, model=model)
    return _set_depth(state, clip, cfg.depth_model)


def track(state: dict, cfg: PrepareConfig, tracker, threads: int | None = None) -> dict:
    """+ dense 3D tracks of every pixel of frame 0 (``tracker``: a D3DPTPredictor)."""
    a = state["arrays"]
    if "depth" not in a:
        raise InputError("no depth to track with")
    with torch_threads(threads):
        tr = tracker.track(a["frames"], a["depth"], a["K"], query_frame=0)
    return _with_arrays(state, tracks_xy=tr.xy, tracks_depth=tr.depth, tracks_visible=tr.visible)


def field(state: dict, cfg: PrepareConfig):
    """The pseudo 4D Gaussian field of the tracks (colours from frame 0): a PseudoGaussianField."""
    from gsdit.field import from_tracks

    a = state["arrays"]
    tr = Tracks(
        xy=a["tracks_xy"], depth=a["tracks_depth"], visible=a["tracks_visible"], query_frame=0, K=a["K"]
    )
    return from_tracks(tr, a["frames"], K=a["K"], keep_occluded=cfg.keep_occluded)


def render(state: dict, cfg: PrepareConfig, fld) -> dict:
    """+ ``guidance``: ``fld`` rendered along the clip's own cameras; depth and tracks dropped."""
    from gsdit.dit.pairs import render_pair_guidance

    guidance = render_pair_guidance(fld, state["arrays"]["frames"].shape[0], cfg.backend)
    drop = ("depth", "depth_completed", "tracks_xy", "tracks_depth", "tracks_visible")
    return _with_arrays(state, drop=drop, guidance=np.ascontiguousarray(guidance))


def write_pair(
    folder: Path, video: np.ndarray, guidance: np.ndarray, caption: str, fps: float, crf: int
) -> Path:
    """``folder/{video.mp4, guidance.mp4, caption.txt}`` (the GS-DiT pair layout), all or nothing."""
    with atomic_dir(folder) as tmp:
        write_video(tmp / "video.mp4", video, fps, crf=crf)
        write_video(tmp / "guidance.mp4", guidance, fps, crf=crf)
        (tmp / "caption.txt").write_text(caption + "\n")
    return folder


def write(state: dict, cfg: PrepareConfig, out: str | Path, key: str | None = None) -> dict:
    """Write the pair to ``out/NAME/``, then its done record (``out/.prepare/done/NAME.json``); returns it."""
    out, m, a = Path(out), state["meta"], state["arrays"]
    t0 = time.perf_counter()
    write_pair(out / m["name"], a["frames"], a["guidance"], m["caption"], m["fps"], cfg.crf)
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
    """The depth model of ``cfg`` (a transformers model folder or hub id) on ``device``."""
    from gsdit.depth import DepthModel

    return DepthModel.from_pretrained(cfg.depth_model, device=device)


def load_tracker(cfg: PrepareConfig, device: str = "cpu"):
    """D3D-PT (``cfg.weights``, default the shipped weights) on ``device``."""
    from gsdit.tracking.predictor import D3DPTPredictor

    return D3DPTPredictor.from_pretrained(
        cfg.weights, device=device, init=cfg.init, init_weights=cfg.init_weights, init_stride=cfg.init_stride
    )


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
