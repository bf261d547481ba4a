"""Throughput of ``gsdit prepare`` on Ray Data with 1 and 2 CPU workers: scaling efficiency, time per stage.

    .venv/bin/python benchmarks/prepare.py                         # benchmarks/results/prepare.{json,md,png}
    .venv/bin/python benchmarks/prepare.py --clips 4 --out /tmp/p  # a quick look

One run builds a synthetic corpus (``--clips`` clips of :func:`gsdit.synth.make_scene`, ``--frames`` frames
at ``--size``, with their exact depth as depth files) and prepares it once per CPU count (``--cpus``, default
1 and 2), each time into a fresh folder with a fresh embedded Ray of that many CPUs (``ray.init(num_cpus=N)``,
its processes pinned to N cores with ``sched_setaffinity``: N CPU workers on N cores). The stages keep
their default resources, one CPU per task or actor: D3D-PT, the slow stage, gets a pool of N actors.
Reported per run:

- ``pipeline_s``: from building the Ray Dataset to the last result (worker start-up and imports included);
  ``clips_per_s`` = clips / pipeline_s;
- ``steady_clips_per_s``: (clips − 1) / (last − first done record's time): the rate once the pipeline is
  full, without the start-up;
- scaling efficiency at N CPUs: throughput(N) / (N · throughput(1)), for both rates;
- per stage: seconds per clip (one worker's time, summed over clips / clips) from ``summary.json``.

Ray's own start (``ray_start_s``) is measured apart. The machine's load average at the start and the end
are recorded: other jobs on a shared machine make every number noisy. ``--render-only`` re-renders the
table and the plot from the JSON.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import shlex
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from gsdit.utils.devices import cpu_name

REPO = Path(__file__).resolve().parents[1]
RESULTS = REPO / "benchmarks" / "results"


def _commit() -> str | None:
    try:
        return subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=REPO, capture_output=True, text=True, check=True
        ).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return None


def make_corpus(root: Path, clips: int, frames: int, size: tuple[int, int]) -> None:
    """``root/clipNN/{video.mp4, depth.npy, caption.txt}`` of synthetic scenes (seeds 700 + i)."""
    from gsdit.io.video import write_video
    from gsdit.synth import make_scene, render_scene

    for i in range(clips):
        r = render_scene(make_scene(seed=700 + i, num_frames=frames, height=size[0], width=size[1]))
        d = root / f"clip{i:02d}"
        d.mkdir(parents=True, exist_ok=True)
        write_video(d / "video.mp4", r.rgb, fps=8, crf=12)
        np.save(d / "depth.npy", r.depth)
        (d / "caption.txt").write_text(f"synthetic scene {i}\n")


def run_once(src: Path, out: Path, cpus: int, frames: int, size: tuple[int, int]) -> dict:
    """One prepare run with a fresh embedded Ray of ``cpus`` CPUs."""
    import ray

    from gsdit.dit.pair_options import PairOptions
    from gsdit.prepare import PrepareConfig, prepare

    allowed = sorted(os.sched_getaffinity(0))
    if cpus > len(allowed):
        raise SystemExit(f"--cpus {cpus}: this process may use {len(allowed)} cores")
    os.sched_setaffinity(0, allowed[:cpus])  # Ray's processes inherit it: N workers on N cores
    t0 = time.perf_counter()
    try:
        ray.init(address="local", num_cpus=cpus, include_dashboard=False, log_to_driver=False)
        ray_start = time.perf_counter() - t0
        try:
            cfg = PrepareConfig(PairOptions(frames=frames, size=f"{size[0]}x{size[1]}"))
            result = prepare(src, out, cfg, progress=False, say=lambda m: None)
        finally:
            ray.shutdown()
    finally:
        os.sched_setaffinity(0, allowed)
    s = result.summary
    finished = sorted(
        json.loads(p.read_text())["finished"] for p in (out / ".prepare" / "done").glob("*.json")
    )
    span = finished[-1] - finished[0] if len(finished) > 1 else float("nan")
    return {
        "cpus": cpus,
        "cores": allowed[:cpus],
        "clips": s["total"],
        "done": s["done"],
        "failed": s["failed"],
        "ray_start_s": round(ray_start, 3),
        "pipeline_s": s["pipeline_s"],
        "clips_per_s": s["clips_per_s"],
        "steady_clips_per_s": round((len(finished) - 1) / span, 4) if span > 0 else None,
        "stages": s["stages"],
    }


def _efficiency(runs: list[dict], key: str) -> dict[str, float | None]:
    base = next((r[key] for r in runs if r["cpus"] == 1), None)
    out = {}
    for r in runs:
        ok = base and r[key]
        out[str(r["cpus"])] = round(r[key] / (r["cpus"] * base), 3) if ok else None
    return out


def render(doc: dict, out_dir: Path) -> None:
    """``prepare.md`` and ``prepare.png`` from the JSON."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from gsdit.io.atomic import atomic_path, save_figure

    runs = doc["runs"]
    stages = [s for s in ("decode", "depth", "track", "field", "render", "write") if s in runs[0]["stages"]]
    lines = [
        "# gsdit prepare: throughput on Ray Data with 1 and 2 CPU workers",
        "",
        "Written by `benchmarks/prepare.py` in one run:",
        "",
        "```",
        doc["command"],
        "```",
        "",
        f"{doc['date']}, commit `{doc['commit']}`. Machine: {doc['machine']}. Load average at start / end: "
        f"{' '.join(f'{v:.1f}' for v in doc['loadavg_start'])} / "
        f"{' '.join(f'{v:.1f}' for v in doc['loadavg_end'])} (the cores are shared with other jobs: noisy).",
        "",
        f"Corpus: {doc['clips']} synthetic clips of {doc['frames']} frames at "
        f"{doc['size'][0]}×{doc['size'][1]} with depth files; default stage resources (one CPU per task or "
        "actor); a fresh embedded Ray per run.",
        "",
        "| CPU workers | pipeline s | clips/s | efficiency | steady clips/s | steady efficiency "
        "| Ray start s |",
        "|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in runs:
        c = str(r["cpus"])
        eff, steady = doc["efficiency"][c], doc["steady_efficiency"][c]
        eff = "–" if eff is None else eff
        steady = "–" if steady is None else steady
        lines.append(
            f"| {r['cpus']} | {r['pipeline_s']:.1f} | {r['clips_per_s']:.3f} | {eff} | "
            f"{r['steady_clips_per_s'] or float('nan'):.3f} | {steady} | {r['ray_start_s']:.1f} |"
        )
    effs = [v for k in ("efficiency", "steady_efficiency") for v in doc[k].values() if v is not None]
    above = any(v > 1.02 for v in effs)
    lines += [
        "",
        "Efficiency at N workers: throughput(N) / (N · throughput(1)). Steady: (clips − 1) / the time "
        "between the first and the last done record (start-up excluded)."
        + (
            " An efficiency above 1 is no real superlinear scaling: the runs met different loads from the "
            "other jobs on these cores, and with 1 CPU the D3D-PT actor and the tasks share one core."
            if above
            else ""
        ),
        "",
        "Seconds per clip in each stage (one worker's time; summed over the clips / clips):",
        "",
        "| CPU workers | " + " | ".join(stages) + " |",
        "|---:|" + "---:|" * len(stages),
    ]
    for r in runs:
        lines.append(
            f"| {r['cpus']} | "
            + " | ".join(f"{r['stages'][s]['seconds_per_clip']:.3f}" for s in stages)
            + " |"
        )
    lines += ["", "![throughput and stage times](prepare.png)", ""]
    with atomic_path(out_dir / "prepare.md") as tmp:
        tmp.write_text("\n".join(lines))

    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 3.6))
    cpus = [r["cpus"] for r in runs]
    a.plot(cpus, [r["clips_per_s"] for r in runs], "o-", label="whole run")
    a.plot(cpus, [r["steady_clips_per_s"] or np.nan for r in runs], "s-", label="steady")
    base = runs[0]["clips_per_s"] / runs[0]["cpus"]
    a.plot(cpus, [base * c for c in cpus], ":", color="grey", label="linear (whole run)")
    a.set(xlabel="CPU workers", ylabel="clips / s", xticks=cpus, title="throughput")
    a.legend()
    width = 0.8 / len(runs)
    for i, r in enumerate(runs):
        x = np.arange(len(stages)) + i * width
        b.bar(x, [r["stages"][s]["seconds_per_clip"] for s in stages], width, label=f"{r['cpus']} CPU")
    b.set(
        xticks=np.arange(len(stages)) + width * (len(runs) - 1) / 2, ylabel="s / clip", title="time per stage"
    )
    b.set_xticklabels(stages)
    b.legend()
    fig.tight_layout()
    save_figure(fig, out_dir / "prepare.png", dpi=120)


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--clips", type=int, default=12)
    p.add_argument("--frames", type=int, default=17)
    p.add_argument("--size", default="64x96", help="HEIGHTxWIDTH (multiples of 16)")
    p.add_argument("--cpus", type=int, nargs="+", default=[1, 2])
    p.add_argument("--out", type=Path, default=RESULTS, help="where prepare.{json,md,png} go")
    p.add_argument("--render-only", action="store_true")
    args = p.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    if args.render_only:
        render(json.loads((args.out / "prepare.json").read_text()), args.out)
        return
    os.environ.setdefault("HF_HUB_OFFLINE", "1")
    size = tuple(int(v) for v in args.size.lower().split("x"))
    doc = {
        "command": shlex.join([".venv/bin/python", "benchmarks/prepare.py", *(argv or sys.argv[1:])]),
        "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "commit": _commit(),
        "machine": f"{cpu_name()} ({os.cpu_count()} cores), {platform.system()} {platform.release()}",
        "loadavg_start": list(os.getloadavg()),
        "clips": args.clips,
        "frames": args.frames,
        "size": list(size),
        "runs": [],
    }
    with tempfile.TemporaryDirectory(prefix="gsdit-prepare-bench-") as d:
        src = Path(d) / "src"
        make_corpus(src, args.clips, args.frames, size)
        for n in args.cpus:
            r = run_once(src, Path(d) / f"out-{n}", n, args.frames, size)
            print(json.dumps({k: v for k, v in r.items() if k != "stages"}), flush=True)
            doc["runs"].append(r)
    doc["loadavg_end"] = list(os.getloadavg())
    doc["efficiency"] = _efficiency(doc["runs"], "clips_per_s")
    doc["steady_efficiency"] = _efficiency(doc["runs"], "steady_clips_per_s")
    from gsdit.io.atomic import atomic_path

    with atomic_path(args.out / "prepare.json") as tmp:
        tmp.write_text(json.dumps(doc, indent=1) + "\n")
    render(doc, args.out)
    print(f"wrote {args.out / 'prepare.json'}, prepare.md, prepare.png")


if __name__ == "__main__":
    main()
