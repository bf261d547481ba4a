"""What ``gsdit prepare`` makes (:class:`PrepareConfig`), what each stage may use (:class:`StageResources`).

A :class:`PrepareConfig` holds the :class:`~gsdit.dit.pair_options.PairOptions` of ``gsdit dit pairs`` (the
recipe: frames, size, field, tracker, depth, rasterizer; the same flags with the same meaning) and what only
``gsdit prepare`` sets: the resize mode, the D3D-PT weights and initialisation, the videos' crf. With the
defaults of these, a clip's pair is the one ``gsdit dit pairs --clips`` makes of it.

The config decides the bytes of every pair, so its :meth:`PrepareConfig.key` is stored in each clip's done
record: a rerun skips a clip only when the key (and the clip's inputs) are unchanged. Resources decide only
where and how fast a stage runs (never its output), so they are not part of the key.

``--stage NAME:KEY=VALUE,...`` sets one stage's resources, e.g. ``--stage track:gpus=1,workers=8`` or
``--stage depth:gpus=0.5,batch=8``. Keys: ``cpus`` (per task / actor), ``gpus`` (per actor: model stages;
``auto`` = 1 when the cluster has GPUs, else 0), ``workers`` (actor pool size of a model stage, at most this
many tasks at once for the others; default: as many as the resources allow) and ``batch`` (clips per call of
a model stage's actor).
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass, field, fields, replace
from pathlib import Path

from gsdit.depth.models import DEFAULT_DEPTH_MODEL
from gsdit.dit.pair_options import PairOptions, check_pair_options
from gsdit.errors import InputError

__all__ = [
    "STAGES",
    "MODEL_STAGES",
    "PrepareConfig",
    "StageResources",
    "default_resources",
    "parse_stage_options",
    "check_config",
]

STAGES = ("decode", "depth", "track", "field", "render", "write")
"""The per-clip stages in order (:mod:`gsdit.prepare.stages`); ``field`` and ``render`` share a Ray step."""

MODEL_STAGES = ("depth", "track")
"""Stages that hold a model: each runs in a pool of Ray actors that load it once."""

RAY_STEPS = ("decode", "depth", "track", "render", "write")
"""The Ray Data steps whose resources ``--stage`` sets (``render`` builds the field too)."""

RESIZE_MODES = ("crop", "resize", "pad")


@dataclass(frozen=True)
class PrepareConfig:
    """How each clip becomes a GS-DiT pair (everything here changes the output bytes)."""

    pair: PairOptions = field(default_factory=PairOptions)  # the recipe (gsdit dit pairs' options)
    resize_mode: str = "crop"  # crop, resize or pad (gsdit.io.preprocess); gsdit dit pairs crops
    weights: str | None = None  # D3D-PT weights (None: the shipped d3dpt-cpu-small, as gsdit dit pairs)
    init: str = "lk"  # D3D-PT sparse initialisation (lk; cotracker3 needs init_weights)
    init_weights: str | None = None
    init_stride: int | None = None
    crf: int = 12  # H.264 quality of video.mp4 and guidance.mp4 (12: as gsdit dit pairs writes them)

    @property
    def frames(self) -> int:
        return self.pair.frames

    @property
    def depth_model(self) -> str:
        """The depth model of clips without depth files (``--depth``, default the package's)."""
        return self.pair.depth or DEFAULT_DEPTH_MODEL

    def tracker_options(self) -> dict:
        """The options of ``opts.tracker`` beyond gsdit dit pairs' (D3D-PT: weights, initialisation)."""
        if self.pair.tracker != "d3dpt":
            return {}
        return {
            "weights": self.weights,
            "init": self.init,
            "init_weights": self.init_weights,
            "init_stride": self.init_stride,
        }

    def extra_record(self) -> dict:
        """What ``pair.json`` records beyond ``options``: the prepare-only settings that differ from the
        defaults (none: the pair is gsdit dit pairs' own)."""
        default = PrepareConfig(self.pair)
        changed = {
            f.name: getattr(self, f.name)
            for f in fields(self)
            if f.name != "pair" and getattr(self, f.name) != getattr(default, f.name)
        }
        return {"prepare": changed} if changed else {}

    def settings(self) -> dict:
        """The JSON-able settings (with the D3D-PT weights file's size and time, so new weights redo)."""
        from gsdit.dit.pair_steps import options_record  # noqa: PLC0415 - the pair code, only here

        d = {f.name: getattr(self, f.name) for f in fields(self) if f.name != "pair"}
        d["pair"] = options_record(self.pair)
        d["weights_file"] = _weights_stamp(self.weights)
        return d

    def key(self) -> str:
        """A short hash of :meth:`settings`: equal keys make equal pairs."""
        text = json.dumps(self.settings(), sort_keys=True)
        return hashlib.sha1(text.encode()).hexdigest()[:16]

    def with_(self, **changes) -> PrepareConfig:
        return replace(self, **changes)


def _weights_stamp(weights: str | None) -> list | None:
    from gsdit.tracking.predictor import default_weights  # torch: only when the key is needed
    from gsdit.tracking.weights import weight_paths

    st, _ = weight_paths(default_weights() if weights is None else Path(weights))
    try:
        s = st.stat()
    except OSError:
        return None
    return [st.name, s.st_size, s.st_mtime_ns]


def check_config(cfg: PrepareConfig) -> None:
    """What needs no file in ``cfg``, checked before any work (an :class:`InputError` naming the flag)."""
    if not isinstance(cfg.pair, PairOptions):
        raise InputError(f"PrepareConfig.pair must be a PairOptions, got {type(cfg.pair).__name__}")
    check_pair_options(cfg.pair)
    if cfg.pair.references is not None:
        raise InputError(
            "--references: gsdit prepare builds the field of frame 0's tracks; multi-reference pairs are "
            "made by gsdit dit pairs --clips"
        )
    if cfg.resize_mode not in RESIZE_MODES:
        raise InputError(f"--resize-mode must be one of {', '.join(RESIZE_MODES)}, got {cfg.resize_mode!r}")
    if not 0 <= cfg.crf <= 51:
        raise InputError(f"--crf must be in 0..51, got {cfg.crf}")
    if cfg.init not in ("lk", "cotracker3"):
        raise InputError(f"--init must be lk or cotracker3, got {cfg.init!r}")
    if (cfg.init == "cotracker3") != (cfg.init_weights is not None):
        raise InputError("--init cotracker3 goes with --init-weights PATH (and --init-weights with it)")
    if cfg.init_stride is not None and cfg.init_stride < 1:
        raise InputError(f"--init-stride must be >= 1, got {cfg.init_stride}")
    if cfg.pair.tracker != "d3dpt" and cfg.extra_record().get("prepare", {}).keys() & {
        "weights",
        "init",
        "init_weights",
        "init_stride",
    }:
        raise InputError("--weights, --init, --init-weights, --init-stride are D3D-PT's: --tracker d3dpt")


@dataclass(frozen=True)
class StageResources:
    """What one Ray step asks for: CPUs (and GPUs) per task or actor, how many at once, clips per call."""

    cpus: float = 1.0
    gpus: float | str = 0.0  # a number, or "auto" (model stages: 1 when the cluster has GPUs)
    workers: int | None = None  # None: as many as the cluster's resources allow
    batch: int = 1  # clips per actor call (model stages)

    def resolved(self, cluster_gpus: float) -> StageResources:
        """``gpus="auto"`` made a number for a cluster with ``cluster_gpus`` GPUs."""
        if self.gpus == "auto":
            return replace(self, gpus=1.0 if cluster_gpus > 0 else 0.0)
        return self

    def threads(self) -> int:
        """Torch threads a task of this stage uses: its whole CPUs (at least 1)."""
        return max(1, int(self.cpus))


def default_resources() -> dict[str, StageResources]:
    """One CPU per task; model stages take a GPU each when the cluster has GPUs; depth: 4 clips a call."""
    return {
        "decode": StageResources(),
        "depth": StageResources(gpus="auto", batch=4),
        "track": StageResources(gpus="auto"),
        "render": StageResources(),
        "write": StageResources(),
    }


def _number(stage: str, key: str, text: str, integer: bool = False) -> float | int:
    try:
        v = int(text) if integer else float(text)
    except ValueError:
        kind = "an integer" if integer else "a number"
        raise InputError(f"--stage {stage}: {key} must be {kind}, got {text!r}") from None
    if not math.isfinite(v) or v < 0 or (integer and v < 1):
        raise InputError(f"--stage {stage}: {key} must be {'>= 1' if integer else '>= 0'}, got {text}")
    return v


def parse_stage_options(specs: list[str] | None) -> dict[str, StageResources]:
    """``["track:gpus=1,workers=4", ...]`` → the resources of every Ray step (defaults for the others)."""
    res = default_resources()
    for spec in specs or []:
        stage, sep, rest = str(spec).partition(":")
        stage = stage.strip()
        if stage not in RAY_STEPS:
            raise InputError(f"--stage {spec!r}: stage must be one of {', '.join(RAY_STEPS)}")
        if not sep or not rest.strip():
            raise InputError(f"--stage {spec!r}: expected {stage}:KEY=VALUE[,KEY=VALUE] (cpus, gpus, ...)")
        changes: dict = {}
        for part in rest.split(","):
            key, eq, value = (s.strip() for s in part.partition("="))
            if not eq:
                raise InputError(f"--stage {spec!r}: expected KEY=VALUE, got {part!r}")
            if key == "cpus":
                changes["cpus"] = _number(stage, key, value)
            elif key == "gpus":
                changes["gpus"] = "auto" if value == "auto" else _number(stage, key, value)
            elif key == "workers":
                changes["workers"] = _number(stage, key, value, integer=True)
            elif key == "batch":
                if stage not in MODEL_STAGES:
                    raise InputError(f"--stage {spec!r}: batch is for the model stages (depth, track)")
                changes["batch"] = _number(stage, key, value, integer=True)
            else:
                raise InputError(f"--stage {spec!r}: unknown key {key!r} (cpus, gpus, workers, batch)")
        res[stage] = replace(res[stage], **changes)
    for stage, r in res.items():
        if r.cpus == 0 and r.gpus in (0, 0.0):
            raise InputError(f"--stage {stage}: needs cpus > 0 or gpus > 0")
    return res


@dataclass
class StageTimes:
    """Seconds spent per stage, summed over clips (the summary's clips/s per stage)."""

    seconds: dict[str, float] = field(default_factory=dict)
    clips: dict[str, int] = field(default_factory=dict)

    def add(self, times: dict[str, float]) -> None:
        for stage, s in times.items():
            self.seconds[stage] = self.seconds.get(stage, 0.0) + float(s)
            self.clips[stage] = self.clips.get(stage, 0) + 1

    def table(self) -> dict[str, dict]:
        """{stage: {clips, seconds, seconds_per_clip, clips_per_s}} in stage order; clips/s per worker."""
        out = {}
        for stage in STAGES:
            if stage not in self.clips:
                continue
            n, s = self.clips[stage], self.seconds[stage]
            out[stage] = {
                "clips": n,
                "seconds": round(s, 4),
                "seconds_per_clip": round(s / n, 4),
                "clips_per_s": round(n / s, 4) if s > 0 else None,
            }
        return out
