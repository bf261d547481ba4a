"""What a ``gsdit prepare`` output folder remembers between runs: done and failure records, and the plan
of a rerun (which clips to skip).

Layout of ``OUT``::

    OUT/NAME/video.mp4, guidance.mp4, caption.txt, coverage.npz, pair.json
                                     the pair (the layout of gsdit dit pairs; written all or nothing)
    OUT/.prepare/done/NAME.json      done record: written after the pair, atomically (gsdit.io.atomic)
    OUT/.prepare/failed/NAME.json    failure record: stage, reason (removed when the clip later succeeds)
    OUT/failures.jsonl               one line per clip that is failed now: {"clip", "stage", "reason", ...}
    OUT/summary.json                 the last run's summary (done / skipped / failed, clips/s per stage)

A clip is *done* when its done record names the current settings key and the same input fingerprint and
its pair folder holds every pair file (:data:`PAIR_FILES`); a rerun skips it. A pair without a done record
(a run killed between the two writes) is redone. A clip whose failure record has the current key and
inputs is skipped as a known failure unless ``--retry-failed``; a changed input file (size or time) is
tried again.
``.prepare`` starts with a dot, so readers of the pair layout (:func:`gsdit.dit.data.list_samples`) skip it.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from pathlib import Path

from gsdit.dit.pair_files import PAIR_FILES
from gsdit.io.atomic import atomic_path

__all__ = [
    "RECORDS_DIR",
    "PAIR_FILES",
    "done_path",
    "failed_path",
    "read_record",
    "write_done",
    "write_failure",
    "clear_failure",
    "write_failures_jsonl",
    "write_summary",
    "Plan",
    "plan_run",
]

RECORDS_DIR = ".prepare"


def done_path(out: str | Path, name: str) -> Path:
    return Path(out) / RECORDS_DIR / "done" / f"{name}.json"


def failed_path(out: str | Path, name: str) -> Path:
    return Path(out) / RECORDS_DIR / "failed" / f"{name}.json"


def _write_json(path: Path, obj) -> None:
    with atomic_path(path) as tmp:
        tmp.write_text(json.dumps(obj, indent=1, sort_keys=True) + "\n")


def read_record(path: Path) -> dict | None:
    """A record, or None when it is missing or unreadable (then the clip is simply not done)."""
    try:
        rec = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    return rec if isinstance(rec, dict) else None


def write_done(out: str | Path, name: str, record: dict) -> Path:
    path = done_path(out, name)
    _write_json(path, record)
    return path


def write_failure(out: str | Path, item: dict, stage: str, reason: str, key: str) -> Path:
    """The failure record of ``item`` (read back into ``failures.jsonl``)."""
    path = failed_path(out, item["name"])
    rec = {
        "clip": item["name"],
        "stage": stage,
        "reason": reason,
        "source": item["video"] if not item.get("tar") else f"{item['tar']}:{item['video']}",
        "key": key,
        "inputs": item.get("inputs"),
        "time": time.time(),
    }
    _write_json(path, rec)
    return path


def clear_failure(out: str | Path, name: str) -> None:
    failed_path(out, name).unlink(missing_ok=True)


def write_failures_jsonl(out: str | Path, names: list[str] | None = None) -> list[dict]:
    """``OUT/failures.jsonl`` from the failure records (of ``names``, default all), written atomically;
    returns its lines. Without failures an empty file is written (a stale list never survives)."""
    folder = Path(out) / RECORDS_DIR / "failed"
    paths = sorted(folder.glob("*.json")) if folder.is_dir() else []
    wanted = None if names is None else set(names)
    lines = []
    for p in paths:
        rec = read_record(p)
        if rec is None or (wanted is not None and rec.get("clip") not in wanted):
            continue
        lines.append({k: rec.get(k) for k in ("clip", "stage", "reason", "source", "time")})
    with atomic_path(Path(out) / "failures.jsonl") as tmp:
        tmp.write_text("".join(json.dumps(line) + "\n" for line in lines))
    return lines


def write_summary(out: str | Path, summary: dict) -> Path:
    path = Path(out) / "summary.json"
    _write_json(path, summary)
    return path


@dataclass
class Plan:
    """Which clips a run works on: ``todo``; ``done`` (skipped, complete); ``failed`` (skipped, known)."""

    todo: list[dict] = field(default_factory=list)
    done: list[dict] = field(default_factory=list)
    failed: list[dict] = field(default_factory=list)


def _pair_complete(out: Path, name: str) -> bool:
    return all((out / name / f).is_file() for f in PAIR_FILES)


def plan_run(items: list[dict], out: str | Path, key: str, retry_failed: bool = False) -> Plan:
    """Split ``items`` by their records in ``out`` (module docstring)."""
    out, plan = Path(out), Plan()
    for it in items:
        rec = read_record(done_path(out, it["name"]))
        if (
            rec is not None
            and rec.get("key") == key
            and rec.get("inputs") == it.get("inputs")
            and _pair_complete(out, it["name"])
        ):
            plan.done.append(it)
            continue
        fail = None if retry_failed else read_record(failed_path(out, it["name"]))
        if fail is not None and fail.get("key") == key and fail.get("inputs") == it.get("inputs"):
            plan.failed.append(it)
            continue
        plan.todo.append(it)
    return plan
