"""``prepare(SOURCE, OUT)``: the driver of ``gsdit prepare`` — checks, plan, Ray, records, summary.

Order (bad input stops before anything is created): options → ``OUT`` writable → SOURCE's clips → the Ray
address answers → the models the clips need exist (D3D-PT weights; the depth model's config when a clip has
no depth file) → the plan (clips done or known failed before are skipped; nothing left: say so, touch
nothing) → Ray → the pipeline (:mod:`gsdit.prepare.engine`), whose result rows become failure records as
they arrive → ``failures.jsonl``, ``summary.json``.

Exit codes (:attr:`PrepareResult.exit_code`, the CLI's): **0** every clip of SOURCE has its pair (made now
or before); **1** some clips failed (now or before, listed in ``OUT/failures.jsonl``); **2** bad input,
nothing done; 130 interrupted (a rerun resumes).
"""

from __future__ import annotations

import json
import logging
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

from gsdit.errors import InputError
from gsdit.io.outputs import check_writable_dir
from gsdit.prepare.cluster import check_address, cluster_resources, start_ray
from gsdit.prepare.config import PrepareConfig, StageResources, StageTimes, check_config, parse_stage_options
from gsdit.prepare.records import (
    RECORDS_DIR,
    plan_run,
    write_failure,
    write_failures_jsonl,
    write_summary,
)
from gsdit.prepare.sources import discover

__all__ = ["PrepareResult", "prepare", "check_models"]

log = logging.getLogger(__name__)

FAILURES_EVERY_S = 2.0  # failures.jsonl is rewritten at most this often during a run (and at its end)


@dataclass
class PrepareResult:
    """What a run did. ``summary`` is what ``summary.json`` holds (None when there was nothing to do)."""

    total: int
    done: int = 0
    skipped: int = 0
    failed: int = 0
    skipped_failed: int = 0
    failures: list[dict] = field(default_factory=list)
    summary: dict | None = None

    @property
    def nothing_to_do(self) -> bool:
        return self.summary is None

    @property
    def exit_code(self) -> int:
        return 1 if self.failed or self.skipped_failed else 0


def check_models(cfg: PrepareConfig, todo: list[dict]) -> bool:
    """The models the clips to do need, checked before any work; returns whether the depth model is used."""
    from gsdit.tracking.predictor import default_weights
    from gsdit.tracking.weights import weight_paths

    st, _ = weight_paths(default_weights() if cfg.weights is None else Path(cfg.weights))
    if cfg.pair.tracker == "d3dpt" and not st.is_file():
        raise InputError(f"--weights: D3D-PT weights not found: {st}")
    if cfg.init_weights is not None and not Path(cfg.init_weights).is_file():
        raise InputError(f"--init-weights not found: {cfg.init_weights}")
    need = any(it.get("depth") is None for it in todo)
    if need:
        from transformers import AutoConfig

        try:
            AutoConfig.from_pretrained(cfg.depth_model)
        except (OSError, ValueError, KeyError) as e:
            n = sum(it.get("depth") is None for it in todo)
            reason = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
            raise InputError(
                f"--depth {cfg.depth_model}: cannot load it ({reason[:160]}); {n} clip(s) have no "
                "depth file: give them depth files, or --depth DIR (a local transformers depth model)"
            ) from None
    return need


def _summary(
    source,
    out,
    cfg,
    res,
    result: PrepareResult,
    times: StageTimes,
    wall: float,
    pipe: float,
    ray_desc,
    cluster,
) -> dict:
    return {
        "format": "gsdit-prepare-summary",
        "version": 1,
        "source": str(source),
        "out": str(out),
        "command": " ".join(sys.argv) if sys.argv and sys.argv[0].endswith("gsdit") else None,
        "total": result.total,
        "done": result.done,
        "skipped": result.skipped,
        "failed": result.failed,
        "skipped_failed": result.skipped_failed,
        "exit_code": result.exit_code,
        "wall_s": round(wall, 3),
        "pipeline_s": round(pipe, 3),
        "clips_per_s": round(result.done / pipe, 4) if pipe > 0 else None,
        "stages": times.table(),
        "stage_note": "seconds: summed over clips (all workers); clips_per_s: per worker of that stage",
        "resources": {k: asdict(v) for k, v in res.items()},
        "ray": {"what": ray_desc, "cluster": cluster},
        "settings": cfg.settings(),
        "key": cfg.key(),
    }


def prepare(
    source: str | Path,
    out: str | Path,
    cfg: PrepareConfig | None = None,
    stages: list[str] | dict[str, StageResources] | None = None,
    *,
    address: str | None = None,
    num_cpus: int | None = None,
    retry_failed: bool = False,
    progress: bool = True,
    verbose: bool = False,
    say=print,
) -> PrepareResult:
    """Prepare the GS-DiT pairs of every clip of ``source`` into ``out`` (module docstring); ``stages``:
    ``--stage`` strings or resources per Ray step; ``say``: where the one-line messages go."""
    import ray  # noqa: F401 - a missing Ray fails here, before any work

    t_start = time.perf_counter()
    cfg = cfg or PrepareConfig()
    check_config(cfg)
    res = stages if isinstance(stages, dict) else parse_stage_options(stages)
    if num_cpus is not None and num_cpus < 1:
        raise InputError(f"--num-cpus must be >= 1, got {num_cpus}")
    if num_cpus is not None and address is not None:
        raise InputError("--num-cpus is for the embedded Ray; a cluster brings its own CPUs (--address)")
    out = check_writable_dir(out, "--out").absolute()
    if Path(source).is_dir() and Path(source).resolve() == out.resolve():
        raise InputError(f"--out {out} is SOURCE itself: write the pairs to another folder")
    items = discover(source)
    resolved = check_address(address)
    key = cfg.key()
    plan = plan_run(items, out, key, retry_failed=retry_failed)
    result = PrepareResult(total=len(items), skipped=len(plan.done), skipped_failed=len(plan.failed))
    if not plan.todo:
        failed = f", {len(plan.failed)} failed before (inputs unchanged; --retry-failed tries again)"
        say(
            f"prepare: nothing to do: {len(plan.done)} of {len(items)} clips done before"
            f"{failed if plan.failed else ''}"
        )
        return result
    use_depth_model = check_models(cfg, plan.todo)

    started, ray_desc = start_ray(resolved, num_cpus, verbose=verbose)
    try:
        import ray.data

        cluster = cluster_resources()
        ctx = ray.data.DataContext.get_current()  # set for this job, put back afterwards (library users)
        saved = (ctx.max_errored_blocks, ctx.enable_progress_bars, ctx.execution_options.preserve_order)
        ctx.max_errored_blocks = len(plan.todo)  # a crashed task loses its clip, not the job
        ctx.enable_progress_bars = progress
        ctx.execution_options.preserve_order = False
        from gsdit.prepare.engine import build_dataset

        (out / RECORDS_DIR).mkdir(parents=True, exist_ok=True)
        say(
            f"prepare: {len(plan.todo)} clips to do ({len(plan.done)} done before, {len(plan.failed)} failed "
            f"before) on {ray_desc}"
        )
        t_pipe = time.perf_counter()
        ds = build_dataset(plan.todo, cfg, res, str(out), key, cluster, use_depth_model)
        by_name = {it["name"]: it for it in plan.todo}
        seen, times, last_flush = set(), StageTimes(), 0.0
        for row in ds.iter_rows():
            name = row["name"]
            seen.add(name)
            times.add(json.loads(row["times"] or "{}"))
            if row["failed_stage"]:
                result.failed += 1
                write_failure(out, by_name[name], row["failed_stage"], row["reason"], key)
                log.warning("%s failed in %s: %s", name, row["failed_stage"], row["reason"])
                if time.perf_counter() - last_flush > FAILURES_EVERY_S:
                    write_failures_jsonl(out, list({it["name"] for it in items}))
                    last_flush = time.perf_counter()
            else:
                result.done += 1
        for name in by_name.keys() - seen:  # a task that crashed beyond its retries (max_errored_blocks)
            result.failed += 1
            reason = "its Ray task failed (worker crashed or was killed; see the Ray logs)"
            write_failure(out, by_name[name], "ray", reason, key)
        pipe = time.perf_counter() - t_pipe
        ctx.max_errored_blocks, ctx.enable_progress_bars, ctx.execution_options.preserve_order = saved
    finally:
        if started:
            ray.shutdown()
    result.failures = write_failures_jsonl(out, [it["name"] for it in items])
    wall = time.perf_counter() - t_start
    result.summary = _summary(source, out, cfg, res, result, times, wall, pipe, ray_desc, cluster)
    write_summary(out, result.summary)
    return result
