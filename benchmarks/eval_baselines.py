"""Evaluate the weight-free tracking baselines (init, DIS) and the novel-view protocol; write the results.

    .venv/bin/python benchmarks/eval_baselines.py                  # everything into benchmarks/results/
    .venv/bin/python benchmarks/eval_baselines.py --no-novel-view  # tracking only (~1-2 min on 2 cores)
    .venv/bin/python benchmarks/eval_baselines.py --only-summary --dataset ../data/gsdit-synth-train

Each evaluation is the same as one CLI command (listed in the written ``eval_baselines.md``):

    gsdit eval tracking --method M --data D --json benchmarks/results/tracking-D-M.json   # M: init, dis
    gsdit eval novel-view --data D --json benchmarks/results/novel-view-D.json           # D: synth, rgbd

plus one plot per data set with both methods (``tracking-D.png``). The synthetic set is the fixed
held-out one of :mod:`gsdit.core.seeds` (seeds 0..7, 24 frames at 256×256), which training never
uses. ``--throughput N`` times the training-set generator on N sequences; ``--dataset DIR`` records the
size of a training set. ``eval_baselines.md`` is always re-rendered from the JSON files in the folder.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path

from gsdit.core.seeds import BENCHMARK_SYNTH_SEEDS, EVAL_NUM_QUERIES
from gsdit.eval.novel_view import eval_novel_view
from gsdit.eval.report import plot_tracking
from gsdit.eval.tracking_runner import eval_tracking
from gsdit.utils.devices import cpu_name
from gsdit.utils.progress import console, make_progress

METHODS = ("init", "dis")
DATA = ("synth", "rgbd")
KEYS = ("average_jaccard", "average_pts_within_thresh", "occlusion_accuracy")
ROOT = Path(__file__).resolve().parent / "results"


def _cpu() -> str:
    return f"{cpu_name()} ({os.cpu_count()} cores)"


def _pct(v) -> str:
    return "–" if v is None else f"{100 * v:.1f}"


def _load(path: Path) -> dict | None:
    return json.loads(path.read_text()) if path.exists() else None


def _throughput(num: int) -> dict:
    """Write ``num`` training sequences to a temporary folder with 2 workers; sequences per minute."""
    import tempfile

    from gsdit.synth.dataset import write_dataset

    with tempfile.TemporaryDirectory() as tmp:
        rep = write_dataset(Path(tmp) / "ds", num, frames=24, height=256, width=256, workers=2)
    return {
        "sequences": rep.written,
        "seconds": rep.seconds,
        "sequences_per_minute": rep.sequences_per_minute,
        "mb_per_sequence": rep.bytes_total / max(rep.written, 1) / 1e6,
        "workers": 2,
        "machine": _cpu(),
    }


def _dataset_summary(root: Path) -> dict:
    files = sorted(root.glob("shard-*/seq-*.npz"))
    size = sum(f.stat().st_size for f in files)
    man = json.loads((root / "dataset.json").read_text())
    n = len(files)
    return {
        "path": str(root),
        "sequences": n,
        "bytes": size,
        "mb_per_sequence": size / max(n, 1) / 1e6,
        "frames": man["frames"],
        "height": man["height"],
        "width": man["width"],
        "seeds": [man["base_seed"], man["base_seed"] + n - 1],
        "rebuild": f"gsdit synth dataset --out {root} --num {n} --frames {man['frames']} --size "
        + (str(man["height"]) if man["height"] == man["width"] else f"{man['height']}x{man['width']}"),
    }


def _markdown(out: Path, seconds: float | None) -> str:
    when = f"; last evaluation run {seconds:.0f} s" if seconds is not None else ""
    lines = [
        "# Baselines: weight-free trackers and the novel-view protocol",
        "",
        "Written by `benchmarks/eval_baselines.py` (equivalent CLI commands below). Machine: "
        f"{_cpu()}, {platform.system()}, CPU only{when} (cores shared with other jobs: timings are noisy).",
        "",
        "## Point tracking (×100)",
        "",
        f"Held-out synthetic set: seeds {BENCHMARK_SYNTH_SEEDS[0]}..{BENCHMARK_SYNTH_SEEDS[-1]} "
        "(gsdit/core/seeds.py), 24 frames at 256×256, exact dense ground truth from frame 0. RGB-D: the "
        "96-frame 7-Scenes recording as 4 clips of 24 frames, ground truth from sensor depth and poses "
        "(gsdit/eval/rgbd_gt.py). "
        f"{EVAL_NUM_QUERIES} fixed random query pixels per video, TAP-Vid 'first' mode, 2D on a 256×256 "
        "raster; 3D = TAPVid-3D metrics with the official median scaling, and without any scaling "
        "('unscaled': the trackers get metric depth, and a 2 % median rescale already exceeds the small "
        "radii).",
        "",
        "| data | method | 2D AJ | 2D <δ avg | 2D OA | 3D AJ | 3D APD | 3D OA | 3D AJ unscaled "
        "| 3D APD unscaled | track s/video | total s |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for data in DATA:
        for method in METHODS:
            rep = _load(out / f"tracking-{data}-{method}.json")
            if rep is None:
                continue
            m2, m3, mu = (rep["metrics"][g] for g in ("tapvid", "tapvid3d", "tapvid3d_unscaled"))
            values = [m2[k] for k in KEYS] + [m3[k] for k in KEYS] + [mu[k] for k in KEYS[:2]]
            cells = " | ".join(_pct(v) for v in values)
            per_video = rep["track_seconds"] / len(rep["videos"])
            lines.append(f"| {data} | {method} | {cells} | {per_video:.2f} | {rep['seconds']:.0f} |")
    lines += ["", "Plots: " + ", ".join(f"`tracking-{d}.png`" for d in DATA) + " (metric against threshold)."]
    nv = {d: _load(out / f"novel-view-{d}.json") for d in DATA}
    if all(nv.values()):
        lines += [
            "",
            "## Novel view (the pseudo 4D Gaussian field rendered; no generative model)",
            "",
            "| data | field | last PSNR | last SSIM | LPIPS | mean PSNR | PSNR covered | coverage | s |",
            "|---|---|---|---|---|---|---|---|---|",
        ]
        for name, fld, key in (
            ("synth, arcball 30°, 8 dirs", "per-frame depth", "synth"),
            ("rgbd, recorded cameras", "frame 0 lifted", "rgbd"),
        ):
            s = nv[key]["summary"]
            last, mean = s["last_frame"], s["mean_over_frames"]
            lp = last["lpips"] if isinstance(last["lpips"], str) else f"{last['lpips']:.3f}"
            lines.append(
                f"| {name} | {fld} | {last['psnr']:.2f} | {last['ssim']:.3f} | {lp} | {mean['psnr']:.2f} | "
                f"{mean['psnr_covered']:.2f} | {mean['coverage']:.3f} | {nv[key]['seconds']:.0f} |"
            )
        lines += [
            "",
            f"LPIPS: {nv['synth']['lpips']}.",
            "",
            "Plots: `novel-view-synth.png`, `novel-view-rgbd.png` (metric against frame).",
        ]
    rate = _load(out / "synth-dataset-throughput.json")
    if rate is not None:
        lines += [
            "",
            "## Training-set generator throughput",
            "",
            f"{rate['sequences']} sequences of 24×256×256 with {rate['workers']} worker processes: "
            f"{rate['sequences_per_minute']:.1f} sequences/min, {rate['mb_per_sequence']:.2f} MB per "
            "sequence (including process start-up; the cores were shared with other jobs).",
        ]
    ds = _load(out / "synth-train-dataset.json")
    if ds is not None:
        lines += [
            "",
            "## Training set",
            "",
            f"`{ds['path']}`: {ds['sequences']} sequences of {ds['frames']} frames at {ds['height']}×"
            f"{ds['width']}, {ds['bytes'] / 1e9:.2f} GB ({ds['mb_per_sequence']:.2f} MB per sequence), "
            f"scene seeds {ds['seeds'][0]}..{ds['seeds'][1]}. Rebuild (deterministic, resumable):",
            "",
            f"    {ds['rebuild']}",
        ]
    lines += [
        "",
        "## Commands",
        "",
        "```",
        *[
            f"gsdit eval tracking --method {m} --data {d} --json benchmarks/results/tracking-{d}-{m}.json"
            for d in DATA
            for m in METHODS
        ],
        *[f"gsdit eval novel-view --data {d} --json benchmarks/results/novel-view-{d}.json" for d in DATA],
        ".venv/bin/python benchmarks/eval_baselines.py --throughput 24  # all of the above, plots, this file",
        "```",
        "",
    ]
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=Path, default=ROOT, help="results folder")
    ap.add_argument("--no-novel-view", action="store_true", help="skip the novel-view protocol")
    ap.add_argument("--only-summary", action="store_true", help="run no evaluation; re-render the summary")
    ap.add_argument("--dataset", type=Path, default=None, help="record the size of this training set")
    ap.add_argument("--throughput", type=int, default=0, help="time writing N training sequences (2 workers)")
    args = ap.parse_args()
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    seconds = None
    if not args.only_summary:
        with make_progress() as progress:
            # 1. Tracking: both baselines on the held-out synthetic set and on the RGB-D recording.
            for data in DATA:
                reports = []
                for method in METHODS:
                    reports.append(eval_tracking(method, data, progress=progress))
                    reports[-1].write(out / f"tracking-{data}-{method}.json")
                plot_tracking(reports, out / f"tracking-{data}.png")
            # 2. Novel view: the arcball protocol on synth, the recorded cameras on RGB-D.
            if not args.no_novel_view:
                for data in DATA:
                    eval_novel_view(data, progress=progress).write(out / f"novel-view-{data}.json")
        seconds = time.perf_counter() - t0
    # 3. Generator throughput and the training set on disk.
    if args.throughput:
        (out / "synth-dataset-throughput.json").write_text(json.dumps(_throughput(args.throughput), indent=1))
    if args.dataset is not None:
        (out / "synth-train-dataset.json").write_text(json.dumps(_dataset_summary(args.dataset), indent=1))
    # 4. The summary with the exact commands.
    (out / "eval_baselines.md").write_text(_markdown(out, seconds))
    console.print(f"wrote {out}/eval_baselines.md in {time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
