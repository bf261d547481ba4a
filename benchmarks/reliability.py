"""The reliability suite as a table: bad inputs and faults tried against gsdit, by category.

    .venv/bin/python benchmarks/reliability.py   # runs tests/reliability → benchmarks/results/reliability.md

Every case is a test in ``tests/reliability/`` (one file per area). Its docstring says what it tries and
whether gsdit 0.1 already answered it well (``(clean before)``) or mishandled it (``(defect before)``); the
test name is ``test_<category>_<what>``. This script runs the suite once and counts the cases per area and
category, with how many pass now.
"""

from __future__ import annotations

import argparse
import ast
import re
import subprocess
import sys
import tempfile
import time
import xml.etree.ElementTree as ET
from collections import Counter
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
SUITE = REPO / "tests" / "reliability"
_BEFORE = re.compile(r"\((defect|clean) before")


def cases() -> list[dict]:
    """Every reliability test: area (its file), category, name, and what gsdit 0.1 did with it."""
    out = []
    for path in sorted(SUITE.glob("test_*.py")):
        area = path.stem.removeprefix("test_")
        for node in ast.parse(path.read_text()).body:
            if isinstance(node, ast.FunctionDef) and node.name.startswith("test_"):
                doc = ast.get_docstring(node) or ""
                m = _BEFORE.search(doc)
                category = node.name.removeprefix("test_").split("_", 1)[0]
                out.append(
                    {
                        "area": area,
                        "category": category,
                        "name": node.name,
                        "file": path.name,
                        "before": m.group(1) if m else "unknown",
                        "doc": doc.splitlines()[0] if doc else "",
                    }
                )
    return out


def run_suite() -> tuple[dict[tuple[str, str], str], float]:
    """{(file, test name): passed|failed|skipped} from one pytest run of the suite, and its seconds."""
    with tempfile.TemporaryDirectory() as d:
        xml = Path(d) / "r.xml"
        t0 = time.perf_counter()
        subprocess.run(
            [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", f"--junitxml={xml}", str(SUITE)],
            cwd=REPO,
            check=False,
        )
        seconds = time.perf_counter() - t0
        results = {}
        for tc in ET.parse(xml).getroot().iter("testcase"):
            file = tc.get("classname", "").rsplit(".", 1)[-1] + ".py"
            name = tc.get("name", "").split("[", 1)[0]
            state = "passed"
            if tc.find("failure") is not None or tc.find("error") is not None:
                state = "failed"
            elif tc.find("skipped") is not None:
                state = "skipped"
            key = (file, name)
            if results.get(key) in ("failed",):
                continue
            results[key] = state
    return results, seconds


def write_table(rows: list[dict], results: dict, seconds: float, path: Path) -> None:
    lines = [
        "# Reliability: bad inputs and faults",
        "",
        "Rerun: `.venv/bin/python benchmarks/reliability.py` (runs `tests/reliability/`, also part of",
        "`make test`).",
        "",
        "Each case asserts what a user expects: exit code 2, one closing `error: …` line naming the input,",
        "and the file tree around the output unchanged (nothing created, nothing deleted) — or, for API",
        "cases, an `InputError` naming the argument; faults (signals, full disks, corrupt checkpoints) leave",
        "no half-written file. *Defect before* = gsdit 0.1 mishandled it (traceback, wrong result, data",
        "loss, code run); *clean before* = it was already answered well and is kept as a guard.",
        "",
        f"Suite run: {len(results)} test functions in {seconds:.0f} s (parametrised cases run within them).",
        "A case is one test function; one whose docstring names neither is counted in neither column. A",
        "skipped case cannot run as this user (root writes to read-only folders).",
        "",
        "| area | category | cases | defect before | clean before | pass now | skipped |",
        "| --- | --- | ---: | ---: | ---: | ---: | ---: |",
    ]
    groups: dict[tuple[str, str], list[dict]] = {}
    for r in rows:
        groups.setdefault((r["area"], r["category"]), []).append(r)
    total = Counter()
    for (area, cat), rs in sorted(groups.items()):
        n = len(rs)
        defect = sum(r["before"] == "defect" for r in rs)
        clean = sum(r["before"] == "clean" for r in rs)
        passed = sum(results.get((r["file"], r["name"])) == "passed" for r in rs)
        skipped = sum(results.get((r["file"], r["name"])) == "skipped" for r in rs)
        total.update(cases=n, defect=defect, clean=clean, passed=passed, skipped=skipped)
        lines.append(f"| {area} | {cat} | {n} | {defect} | {clean} | {passed} | {skipped} |")
    cells = [f"**{total[k]}**" for k in ("cases", "defect", "clean", "passed", "skipped")]
    lines.append("| **all** | | " + " | ".join(cells) + " |")
    lines += [
        "",
        "## The cases",
        "",
        "| area | test | before | what it tries | now |",
        "| --- | --- | --- | --- | --- |",
    ]
    for r in rows:
        state = results.get((r["file"], r["name"]), "not run")
        lines.append(f"| {r['area']} | `{r['name']}` | {r['before']} | {r['doc']} | {state} |")
    path.write_text("\n".join(lines) + "\n")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=REPO / "benchmarks" / "results" / "reliability.md")
    args = ap.parse_args()
    rows = cases()
    results, seconds = run_suite()
    write_table(rows, results, seconds, args.out)
    failed = [k for k, v in results.items() if v == "failed"]
    print(f"{len(rows)} cases, {len(failed)} failing; wrote {args.out.relative_to(REPO)}")


if __name__ == "__main__":
    main()
