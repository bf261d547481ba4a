"""The Ray Data pipeline of ``gsdit prepare``: the stages of :mod:`gsdit.prepare.stages`, one step each.

Steps (each a Ray Data operator; consecutive task steps may be fused by Ray)::

    from_items(one row per clip)
      → decode        map (task)              decode + resize, then the depth file (stage "depth")
      → depth model   map_batches (actors)    only when some clip has no depth file; ``batch`` clips a call
      → track         map_batches (actors)    D3D-PT of frame 0, the model loaded once per actor
      → render        map (task)              field from the tracks + render along the clip's cameras
      → write         map (task)              the pair and its done record; emits a small result row

A row between steps (:func:`pack` / :func:`unpack`)::

    {"name": str, "item": JSON of the item, "meta": JSON of state["meta"],
     "arrays": bytes (numpy .npz, uncompressed, no pickle: the state's arrays),
     "failed_stage": "" | stage, "reason": "" | one line}

A failed clip keeps flowing with empty ``arrays`` and its ``failed_stage``; later steps pass it on, and the
driver writes its failure record. The result rows of the write step are ``{"name", "failed_stage",
"reason", "times"}`` (times: JSON {stage: seconds}).
"""

from __future__ import annotations

import io
import json
import logging
import math
import warnings

import numpy as np

from gsdit.prepare.config import PrepareConfig, StageResources
from gsdit.prepare.stages import (
    StageFailure,
    depth_from_files,
    depth_from_model,
    field,
    load_depth_model,
    load_tracker,
    render,
    run_decode,
    run_stage,
    track,
    write,
)

__all__ = ["pack", "unpack", "build_dataset", "pool_size", "actor_cpu_requests"]

log = logging.getLogger(__name__)


# ---------------------------------------------------------------------------------------------- rows
def pack(state: dict) -> dict:
    """A state as a Ray Data row (module docstring)."""
    buf = io.BytesIO()
    np.savez(buf, **state["arrays"])
    return {
        "name": state["item"]["name"],
        "item": json.dumps(state["item"]),
        "meta": json.dumps(state["meta"]),
        "arrays": buf.getvalue(),
        "failed_stage": "",
        "reason": "",
    }


def unpack(row: dict) -> dict:
    """A Ray Data row back as a state (arrays read without pickle)."""
    with np.load(io.BytesIO(row["arrays"]), allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    return {"item": json.loads(row["item"]), "meta": json.loads(row["meta"]), "arrays": arrays}


def _failed(row: dict, failure: StageFailure, meta: dict | None = None) -> dict:
    return {
        "name": row["name"],
        "item": row["item"],
        "meta": json.dumps(meta) if meta is not None else row.get("meta") or "{}",
        "arrays": b"",
        "failed_stage": failure.stage,
        "reason": failure.reason,
    }


def _step(row: dict, fn) -> dict:
    """``fn(state) -> state`` on a row; failed rows pass through, a new failure marks the row."""
    if row["failed_stage"]:
        return row
    state = unpack(row)
    try:
        return pack(fn(state))
    except StageFailure as f:
        return _failed(row, f, state["meta"])


# ---------------------------------------------------------------------------------------------- steps
def decode_step(row: dict, cfg: PrepareConfig) -> dict:
    """item → decoded clip, with its depth file when it has one."""
    item = json.loads(row["item"])
    try:
        state = run_decode(item, cfg)
        state = run_stage("depth", depth_from_files, state, cfg)
    except StageFailure as f:
        return _failed(row, f)
    return pack(state)


def render_step(row: dict, cfg: PrepareConfig) -> dict:
    """The field of the tracks, rendered along the clip's own cameras."""

    def fn(state):
        fld = run_stage("field", field, state, cfg)
        return run_stage("render", render, state, cfg, fld)

    return _step(row, fn)


def write_step(row: dict, cfg: PrepareConfig, out: str, key: str) -> dict:
    """The pair and its done record; a small result row for the driver."""
    if not row["failed_stage"]:
        state = unpack(row)
        try:
            record = run_stage("write", write, state, cfg, out, key)
            return {
                "name": row["name"],
                "failed_stage": "",
                "reason": "",
                "times": json.dumps(record["times"]),
            }
        except StageFailure as f:
            row = _failed(row, f, state["meta"])
    times = json.loads(row.get("meta") or "{}").get("times", {})
    return {
        "name": row["name"],
        "failed_stage": row["failed_stage"],
        "reason": row["reason"],
        "times": json.dumps(times),
    }


class _ModelStep:
    """A model stage as a Ray actor: the model is loaded once, then ``batch`` clips per call."""

    stage = ""

    def __init__(self, cfg: PrepareConfig, device: str, threads: int) -> None:
        self.cfg, self.threads = cfg, threads
        self.model, self.load_error = None, None
        try:
            self.model = self.load(cfg, device)
        except Exception as e:  # every clip of this actor fails with the reason, the job goes on
            from gsdit.prepare.stages import one_line

            self.load_error = StageFailure(self.stage, f"cannot load the model: {one_line(e)}")

    def load(self, cfg, device):
        raise NotImplementedError

    def run(self, state: dict) -> dict:
        raise NotImplementedError

    def __call__(self, batch):
        import pyarrow as pa

        rows = batch.to_pylist()
        out = []
        for row in rows:
            if self.load_error is not None and not row["failed_stage"]:
                out.append(_failed(row, self.load_error))
            else:
                out.append(_step(row, self.run))
        return pa.Table.from_pylist(out, schema=batch.schema)


class DepthStep(_ModelStep):
    stage = "depth"

    def load(self, cfg, device):
        return load_depth_model(cfg, device)

    def run(self, state):
        return run_stage("depth", depth_from_model, state, self.cfg, self.model, self.threads)


class TrackStep(_ModelStep):
    stage = "track"

    def load(self, cfg, device):
        return load_tracker(cfg, device)

    def run(self, state):
        return run_stage("track", track, state, self.cfg, self.model, self.threads)


# ---------------------------------------------------------------------------------------------- build
def pool_size(r: StageResources, cluster: dict[str, float], clips: int) -> int:
    """Actors of a model stage (a fixed pool): ``workers``, else as many as the cluster's GPUs (or CPUs)
    hold, and no more than there are batches of clips."""
    if r.workers is not None:
        n = r.workers
    elif float(r.gpus) > 0:
        n = int(cluster["GPU"] // float(r.gpus))
    else:
        n = int(cluster["CPU"] // max(r.cpus, 1e-9))
    return max(1, min(n, math.ceil(clips / r.batch)))


def _with_retries(method, fn, retries: dict, **kwargs):
    """``method(fn, **kwargs, **retries)``: a clip that crashes its worker is retried a few times, then lost
    (it becomes a failure) instead of being retried forever (Ray Data's default). Ray versions that no
    longer take these as remote arguments get the call without them."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", category=DeprecationWarning)
        try:
            return method(fn, **kwargs, **retries)
        except TypeError:
            return method(fn, **kwargs)


def _task_step(ds, fn, r: StageResources, **fn_kwargs):
    kwargs = {"fn_kwargs": fn_kwargs, "num_cpus": r.cpus}
    if float(r.gpus) > 0:
        kwargs["num_gpus"] = float(r.gpus)
    if r.workers is not None:
        kwargs["concurrency"] = r.workers
    return _with_retries(ds.map, fn, {"max_retries": 2}, **kwargs)


def actor_cpu_requests(
    res: dict[str, StageResources], pools: dict[str, int], cluster: dict[str, float]
) -> float:
    """The logical CPUs each model actor asks Ray for: its ``cpus``, unless the pools (fixed size: they hold
    their CPUs for the whole run) would leave fewer CPUs than the largest task needs; then the free CPUs
    shared among the actors, possibly 0. The actors still run torch on ``cpus`` threads: only Ray's
    accounting changes, so that a small CPU-only cluster cannot stall with every CPU held by a model actor
    and none left to decode. Returns -1 for no cap."""
    held = sum(res[s].cpus * n for s, n in pools.items())
    task = max(res[s].cpus for s in ("decode", "render", "write"))
    if cluster["CPU"] - held >= task:
        return -1.0
    share = max(0.0, (cluster["CPU"] - task) / sum(pools.values()))
    log.info(
        "model actors would hold %g of %g CPUs: each asks Ray for %.2f CPUs", held, cluster["CPU"], share
    )
    return share


def _actor_step(ds, cls, r: StageResources, cfg: PrepareConfig, size: int, cap: float):
    import ray.data

    gpus = float(r.gpus)
    kwargs = {
        "batch_size": r.batch,
        "batch_format": "pyarrow",
        "compute": ray.data.ActorPoolStrategy(size=size),
        "fn_constructor_kwargs": {
            "cfg": cfg,
            "device": "cuda" if gpus > 0 else "cpu",
            "threads": r.threads(),
        },
        "num_cpus": r.cpus if cap < 0 else min(r.cpus, cap),
    }
    if gpus > 0:
        kwargs["num_gpus"] = gpus
    return _with_retries(ds.map_batches, cls, {"max_restarts": 2, "max_task_retries": 2}, **kwargs)


def build_dataset(
    todo: list[dict],
    cfg: PrepareConfig,
    res: dict[str, StageResources],
    out: str,
    key: str,
    cluster: dict[str, float],
    depth_model: bool,
):
    """The Ray Dataset of ``todo`` (module docstring); ``depth_model``: add the depth model step."""
    import ray.data

    res = {k: v.resolved(cluster["GPU"]) for k, v in res.items()}
    rows = [
        {
            "name": it["name"],
            "item": json.dumps(it),
            "meta": "{}",
            "arrays": b"",
            "failed_stage": "",
            "reason": "",
        }
        for it in todo
    ]
    ds = ray.data.from_items(rows, override_num_blocks=len(rows))
    pools = {
        s: pool_size(res[s], cluster, len(todo)) for s in (("depth", "track") if depth_model else ("track",))
    }
    cap = actor_cpu_requests(res, pools, cluster)
    ds = _task_step(ds, decode_step, res["decode"], cfg=cfg)
    if depth_model:
        ds = _actor_step(ds, DepthStep, res["depth"], cfg, pools["depth"], cap)
    ds = _actor_step(ds, TrackStep, res["track"], cfg, pools["track"], cap)
    ds = _task_step(ds, render_step, res["render"], cfg=cfg)
    ds = _task_step(ds, write_step, res["write"], cfg=cfg, out=str(out), key=key)
    return ds
