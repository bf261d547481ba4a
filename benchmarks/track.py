"""Point-tracking benchmark of the trained D3D-PT tracker: accuracy, depth-shift ablation, speed and memory.

    .venv/bin/python benchmarks/track.py                       # everything into benchmarks/results/
    .venv/bin/python benchmarks/track.py --videos 2 --skip-memory --out /tmp/track   # a quick look
    .venv/bin/python benchmarks/track.py --data synth --threads 1 ...                 # synth only, 1 thread

One run writes ``track.json`` (every number, the exact command, the machine, a timestamp and the weight
files' SHA-256), ``track.md`` (the tables, command at the top), ``track.png`` (bar charts) and one
protocol report per evaluation in ``track-runs/`` (the JSON of
:meth:`gsdit.eval.report.TrackingReport.write`).

A. **Main table.** ``d3dpt`` (``--weights-d3dpt``), ``dis`` and ``init`` through
   :func:`gsdit.eval.tracking_runner.eval_tracking` — the same protocol as ``gsdit eval tracking`` — on the
   held-out synthetic set (seeds 0..7, 24 frames at 256²) and the real RGB-D recording (4 clips of 24
   frames at 640×480; skipped with a note when ``../shared/data`` is absent). TAPVid-3D 3D-AJ / APD / OA
   with the protocol's median scaling, TAP-Vid 2D AJ / <δ avg / OA on the 256² raster, and the tracking
   seconds per video.
B. **Depth-shift ablation.** The paper's claim for the depth branch (GS-DiT §3.2): D3D-PT, which reads the
   depth only through its own branch, should suffer less than the tightly coupled RGB-D RAFT
   (``variant="rgbd_raft"``, ``--weights-rgbd``) when the test depth differs from the training depth.
   Both run through the same predictor (:class:`gsdit.tracking.predictor.D3DPTTracker`), each with the
   clean depth and with three shifts applied to the depth *the tracker receives* (the ground truth stays
   exact): ``noisy`` — D·(1 + 0.05·n), n ~ N(0, 1) per pixel; ``rescaled`` — D·1.5·(1 + u_t), u_t ~
   U(−0.05, 0.05) per frame; ``blurred`` — a Gaussian blur of σ = 3 px normalised over the valid pixels
   (holes stay holes). Noise is drawn from ``default_rng((SHIFT_SEED, condition, crc32(depth)))``, so every
   video gets its own fixed draw. The shifted trackers are temporary methods (``"d3dpt@noisy"``, ...) of
   :func:`gsdit.tracking.api.register_method`. Headline: 3D-AJ. The unscaled 3D-AJ is reported too; it
   cannot forgive ``rescaled`` (a 1.5× depth is 50 % off in metres) and is a check, not a score.
   ``--ablation-pair NAME D3DPT RGBD`` (repeatable) adds further pairs of weights, each pair trained the
   same way (e.g. with the paper's depth initialisation, ``depth_init="reference"``); their methods are
   ``d3dpt-NAME@noisy`` etc., and section B reports every pair.
C. **Speed and memory** at 480×854 on this machine's CPU, every measurement in a fresh subprocess
   (``--threads`` threads): a deterministic synthetic clip (:func:`gsdit.synth.make_scene` seed 0,
   rendered once); dense tracks of every pixel of frame 0 for 24 frames with each method, and 96 frames
   for d3dpt. The peak is the resident-set high-water mark (``VmHWM``, reset through
   ``/proc/self/clear_refs`` after the inputs are loaded; ``ru_maxrss`` where that is refused). Reported:
   the peak, the peak minus the input (frames, depth) and output (``Tracks``) arrays, which necessarily
   grow with T, and that minus the interpreter and libraries (the working memory). For d3dpt also the
   peak while streaming :meth:`~gsdit.tracking.predictor.D3DPTPredictor.iter_track` and dropping each
   batch: the network's working memory, which should not grow with the video length.

Timings come from whatever else runs on the machine: ``track.json`` records the load average at the
start and the end. ``--render-only`` re-renders ``track.md`` and ``track.png`` from ``track.json``.
"""

from __future__ import annotations

import argparse
import datetime
import hashlib
import itertools
import json
import math
import os
import platform
import resource
import shlex
import subprocess
import sys
import tempfile
import time
import zlib
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

from gsdit.core.depth import valid_depth
from gsdit.utils.devices import cpu_name
from gsdit.utils.jsonable import jsonable, portable_paths

__all__ = [
    "CONDITIONS",
    "MAIN_METHODS",
    "VARIANTS",
    "shift_depth",
    "register_shifted_methods",
    "shifted_name",
    "measure",
    "main",
]

REPO = Path(__file__).resolve().parents[1]
ROOT = REPO / "benchmarks" / "results"
DATA = ("synth", "rgbd")
MAIN_METHODS = ("d3dpt", "dis", "init")
VARIANTS = ("d3dpt", "rgbd_raft")
CONDITIONS = ("clean", "noisy", "rescaled", "blurred")
CONDITION_TEXT = {
    "clean": "the exact depth",
    "noisy": "multiplicative Gaussian noise, D·(1 + 0.05·n) per pixel",
    "rescaled": "global ×1.5 and a per-frame jitter of ±5 % (uniform)",
    "blurred": "Gaussian blur σ = 3 px, normalised over the valid pixels",
}
NOISE_SIGMA = 0.05
RESCALE = 1.5
FRAME_JITTER = 0.05
BLUR_SIGMA = 3.0
SHIFT_SEED = 20250302
SHIPPED = "shipped"  # the ablation pair of --weights-d3dpt / --weights-rgbd
MEMORY_SIZE = (480, 854)  # (H, W)
MEMORY_FRAMES = (24, 96)
MEMORY_SEED = 0
KEYS_3D = ("average_jaccard", "average_pts_within_thresh", "occlusion_accuracy")
KEYS_2D = ("average_jaccard", "average_pts_within_thresh", "occlusion_accuracy")
QUICK = {"num_queries": 64, "frames": 8, "size": 64, "memory_size": (120, 214), "memory_frames": (6, 12)}


# ---------------------------------------------------------------------------------------------------------
# B. Depth shifts and the shifted trackers
# ---------------------------------------------------------------------------------------------------------


def shift_depth(
    depth: np.ndarray,  # [T, H, W] float32 metres, 0 / non-finite = no measurement
    condition: str,
    seed: int = SHIFT_SEED,
) -> np.ndarray:  # [T, H, W] float32, 0 where the input had no measurement
    """The depth a shifted tracker receives (module docstring, B); ``clean`` returns ``depth`` as is."""
    if condition not in CONDITIONS:
        raise ValueError(f"condition must be one of {CONDITIONS}, got {condition!r}")
    if condition == "clean":
        return depth
    d = np.asarray(depth, dtype=np.float32)
    valid = valid_depth(d)
    d = np.where(valid, d, 0.0).astype(np.float32)
    rng = np.random.default_rng((int(seed), CONDITIONS.index(condition), zlib.crc32(d.tobytes())))
    if condition == "noisy":
        out = d * (1.0 + NOISE_SIGMA * rng.standard_normal(d.shape)).astype(np.float32)
    elif condition == "rescaled":
        s_t = RESCALE * (1.0 + rng.uniform(-FRAME_JITTER, FRAME_JITTER, size=d.shape[0]))
        out = d * s_t.astype(np.float32)[:, None, None]
    else:
        from scipy.ndimage import gaussian_filter

        sigma = (0.0, BLUR_SIGMA, BLUR_SIGMA)  # within each frame only
        num = gaussian_filter(d, sigma=sigma)  # d is 0 at the holes
        den = gaussian_filter(valid.astype(np.float32), sigma=sigma)
        out = np.where(den > 1e-3, num / np.maximum(den, 1e-3), 0.0)
    return np.where(valid & (out > 0), out, 0.0).astype(np.float32)


def _shifted_tracker(frames, depth, K, *, condition: str, weights: str, **options):
    from gsdit.errors import InputError
    from gsdit.tracking.predictor import D3DPTTracker

    if depth is None:
        raise InputError(f"the depth-shift ablation ({condition}) needs depth; this benchmark gives none")
    return D3DPTTracker(frames, shift_depth(depth, condition), K, weights=weights, **options)


def shifted_name(variant: str, condition: str, pair: str = SHIPPED) -> str:
    """``VARIANT@CONDITION`` for the shipped pair, ``VARIANT-PAIR@CONDITION`` for another."""
    return f"{variant}@{condition}" if pair == SHIPPED else f"{variant}-{pair}@{condition}"


def register_shifted_methods(weights: dict[str, str | os.PathLike], pair: str = SHIPPED) -> list[str]:
    """Register :func:`shifted_name` for every variant -> weight path of ``weights``; the names."""
    from gsdit.tracking.api import register_method

    names = []
    for variant, path in weights.items():
        for condition in CONDITIONS:
            name = shifted_name(variant, condition, pair)
            factory = partial(_shifted_tracker, condition=condition, weights=str(path))
            register_method(name, factory, f"{variant} ({path}) given {CONDITION_TEXT[condition]}")
            names.append(name)
    return names


# ---------------------------------------------------------------------------------------------------------
# C. Speed and memory, one fresh subprocess per measurement
# ---------------------------------------------------------------------------------------------------------


def _status_kb(key: str) -> int | None:
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith(key + ":"):
                return int(line.split()[1])
    except OSError:
        pass
    return None


def _reset_peak() -> bool:
    """Reset the resident-set high-water mark (Linux ≥ 4.0); False where not allowed."""
    try:
        Path("/proc/self/clear_refs").write_text("5")
        return True
    except OSError:
        return False


def _worker(spec: dict[str, Any]) -> dict[str, Any]:
    """One measurement (run in a fresh process): load the clip, track, report times and the peak RSS."""
    import cv2
    import torch

    from gsdit.tracking.api import make_tracker
    from gsdit.tracking.predictor import D3DPTPredictor

    n = int(spec["threads"])
    torch.set_num_threads(n)
    cv2.setNumThreads(n)
    # 1. The runtime (interpreter, libraries), then the inputs.
    rss_runtime = _status_kb("VmRSS")
    folder = Path(spec["clip"])
    T = int(spec["frames"])
    frames = np.load(folder / f"frames-{T}.npy")
    depth = np.load(folder / f"depth-{T}.npy")
    K = np.load(folder / "K.npy")
    rss_inputs = _status_kb("VmRSS")
    in_bytes = frames.nbytes + depth.nbytes
    reset = _reset_peak()
    # 2. Build the tracker (d3dpt: load the weights) and track every pixel of frame 0.
    t0 = time.perf_counter()
    options = {"weights": spec["weights"]} if spec.get("weights") else {}
    out_bytes = 0
    if spec["mode"] == "stream":
        pred = D3DPTPredictor.from_pretrained(spec["weights"])
        t1 = time.perf_counter()
        done = 0
        for ts, xy, dep, vis in pred.iter_track(frames, depth, K, 0):
            done += len(ts)
            del xy, dep, vis
        assert done == T, (done, T)
    else:
        tracker = make_tracker(spec["method"], frames, depth, K, **options)
        t1 = time.perf_counter()
        tracks = tracker.track(0)
        out_bytes = tracks.xy.nbytes + tracks.depth.nbytes + tracks.visible.nbytes
    t2 = time.perf_counter()
    peak = _status_kb("VmHWM") if reset else None
    if peak is None:
        peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss  # kB on Linux
    mb = 1024.0
    return {
        "method": spec["method"],
        "mode": spec["mode"],
        "frames": T,
        "size": list(frames.shape[1:3]),
        "threads": n,
        "torch_threads": torch.get_num_threads(),
        "setup_seconds": t1 - t0,
        "track_seconds": t2 - t1,
        "seconds_per_frame": (t2 - t1) / T,
        "peak_rss_mb": peak / mb,
        "peak_reset_after_inputs": reset,
        "runtime_rss_mb": (rss_runtime or 0) / mb,
        "rss_with_inputs_mb": (rss_inputs or 0) / mb,
        "inputs_mb": in_bytes / 2**20,
        "outputs_mb": out_bytes / 2**20,
        "peak_minus_io_mb": peak / mb - (in_bytes + out_bytes) / 2**20,
        "working_mb": peak / mb - (in_bytes + out_bytes) / 2**20 - (rss_runtime or 0) / mb,
    }


def _write_clip(folder: Path, height: int, width: int, lengths: tuple[int, ...]) -> dict[str, Any]:
    """Render the deterministic memory clip once and store its first T frames for each T in ``lengths``."""
    from gsdit.synth import make_scene, render_scene

    t0 = time.perf_counter()
    scene = make_scene(MEMORY_SEED, num_frames=max(lengths), height=height, width=width)
    r = render_scene(scene)
    for T in lengths:
        np.save(folder / f"frames-{T}.npy", np.ascontiguousarray(r.rgb[:T]))
        np.save(folder / f"depth-{T}.npy", np.ascontiguousarray(r.depth[:T]))
    np.save(folder / "K.npy", r.K[0])
    return {
        "clip": f"gsdit.synth.make_scene(seed={MEMORY_SEED}, num_frames={max(lengths)}, height={height}, "
        f"width={width}); first T frames",
        "render_seconds": time.perf_counter() - t0,
    }


def measure(spec: dict[str, Any]) -> dict[str, Any]:
    """Run one :func:`_worker` measurement in a fresh Python process with ``spec['threads']`` threads."""
    env = dict(os.environ)
    for var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS", "NUMBA_NUM_THREADS"):
        env[var] = str(spec["threads"])
    cmd = [sys.executable, str(Path(__file__).resolve()), "--worker", json.dumps(spec)]
    res = subprocess.run(cmd, env=env, capture_output=True, text=True, cwd=REPO)
    if res.returncode != 0:
        raise RuntimeError(
            f"memory measurement {spec['method']}/{spec['mode']} failed:\n{res.stderr[-2000:]}"
        )
    return json.loads(res.stdout.strip().splitlines()[-1])


def run_speed_memory(
    weights: str, threads: int, size: tuple[int, int], lengths: tuple[int, int], progress
) -> dict[str, Any]:
    """Section C: each method at ``lengths[0]`` frames, d3dpt also at ``lengths[1]``, full and streamed."""
    short, long = lengths
    plan = [
        ("d3dpt", "full", short),
        ("d3dpt", "stream", short),
        ("d3dpt", "full", long),
        ("d3dpt", "stream", long),
        ("dis", "full", short),
        ("init", "full", short),
    ]
    task = progress.add_task(f"speed/memory {size[0]}×{size[1]}", total=len(plan) + 1)
    with tempfile.TemporaryDirectory(prefix="gsdit-bench-track-") as tmp:
        clip = _write_clip(Path(tmp), size[0], size[1], (short, long))
        progress.advance(task)
        rows = []
        for method, mode, T in plan:
            spec = {"method": method, "mode": mode, "frames": T, "threads": threads, "clip": tmp}
            if method == "d3dpt":
                spec["weights"] = weights
            rows.append(measure(spec))
            progress.advance(task)
    return {"size": list(size), "threads": threads, **clip, "measurements": rows}


# ---------------------------------------------------------------------------------------------------------
# A + B. Accuracy through the evaluation protocol
# ---------------------------------------------------------------------------------------------------------


def _summary(report: dict[str, Any]) -> dict[str, Any]:
    m = report["metrics"]
    return {
        "tapvid3d": {k: m.get("tapvid3d", {}).get(k) for k in KEYS_3D},
        "tapvid": {k: m.get("tapvid", {}).get(k) for k in KEYS_2D},
        "tapvid3d_unscaled": {k: m.get("tapvid3d_unscaled", {}).get(k) for k in KEYS_3D},
        "videos": len(report["videos"]),
        "track_seconds_per_video": report["track_seconds"] / max(len(report["videos"]), 1),
        "seconds": report["seconds"],
    }


def _save_run(report: dict[str, Any], out: Path) -> str:
    """The protocol report as ``track-runs/tracking-DATA-METHOD.json`` (no per-run plot)."""
    from gsdit.io.atomic import atomic_path

    name = f"tracking-{report['data']}-{report['method'].replace('@', '-')}.json"
    (out / "track-runs").mkdir(parents=True, exist_ok=True)
    with atomic_path(out / "track-runs" / name) as tmp:
        Path(tmp).write_text(json.dumps(portable_paths(jsonable(report), REPO), indent=1) + "\n")
    return f"track-runs/{name}"


def run_accuracy(
    args, pairs: dict[str, dict[str, str]], datasets: list[str], out: Path, progress
) -> dict[str, Any]:
    """Sections A and B: every (data, method) through :func:`eval_tracking`; summaries and run files.

    ``pairs``: ablation pair name -> {variant: weights}; the ``SHIPPED`` pair's d3dpt is section A's.
    """
    from gsdit.eval.tracking_runner import eval_tracking

    for pair, weights in pairs.items():
        register_shifted_methods(weights, pair)
    proto = {"num_videos": args.videos}
    if args.quick:
        proto.update(num_queries=QUICK["num_queries"], frames=QUICK["frames"], size=QUICK["size"])
    main_: dict[str, dict] = {}
    files: dict[str, str] = {}

    def run(method: str, data: str, **options) -> dict[str, Any]:
        rep = eval_tracking(method, data, progress=progress, **proto, **options).to_json()
        last = progress.tasks[-1] if progress.tasks else None
        if last is not None and last.total is None:  # rgbd tasks have no total: mark them finished
            progress.update(last.id, total=last.completed)
        files[f"{data}/{method}"] = _save_run(rep, out)
        return _summary(rep)

    ablation = {pair: {} for pair in pairs}
    for data in datasets:
        # A. The learned tracker and the two weight-free baselines.
        main_[data] = {}
        for method in MAIN_METHODS:
            options = {"weights": pairs[SHIPPED]["d3dpt"]} if method == "d3dpt" else {}
            main_[data][method] = run(method, data, **options)
        # B. Each pair's two variants under each depth condition (shipped d3dpt clean = the main run).
        for pair in pairs:
            res = ablation[pair][data] = {v: {} for v in VARIANTS}
            for variant in VARIANTS:
                for cond in CONDITIONS:
                    if pair == SHIPPED and variant == "d3dpt" and cond == "clean":
                        res[variant][cond] = main_[data]["d3dpt"]
                    else:
                        res[variant][cond] = run(shifted_name(variant, cond, pair), data)
    return {"main": main_, "ablation": ablation, "run_files": files, "protocol": proto}


# ---------------------------------------------------------------------------------------------------------
# D. Records: machine, weights, JSON, Markdown, plot
# ---------------------------------------------------------------------------------------------------------


def _machine(threads: int) -> dict[str, Any]:
    import cv2
    import torch

    mem = None
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemTotal:"):
                mem = round(int(line.split()[1]) / 2**20, 1)
    except OSError:
        pass
    return {
        "cpu": cpu_name(),
        "cores": os.cpu_count(),
        "memory_gb": mem,
        "system": f"{platform.system()} {platform.release()}",
        "python": platform.python_version(),
        "torch": torch.__version__,
        "numpy": np.__version__,
        "opencv": cv2.__version__,
        "threads": threads,
        "cuda": torch.cuda.is_available(),
    }


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _weights_record(path: str) -> dict[str, Any]:
    from gsdit.errors import InputError
    from gsdit.tracking.weights import weight_paths

    st, js = weight_paths(path)
    for f in (st, js):
        if not f.is_file():
            raise InputError(f"weights not found: {f} (pass --weights-d3dpt / --weights-rgbd)")
    doc = json.loads(js.read_text())
    return {
        "path": str(path),
        "safetensors": str(st),
        "safetensors_sha256": _sha256(st),
        "json_sha256": _sha256(js),
        "config": doc.get("config"),
        "meta": doc.get("meta"),
    }


def _git_commit() -> str | None:
    try:
        res = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=REPO, capture_output=True, text=True, timeout=10
        )
        return res.stdout.strip() or None
    except (OSError, subprocess.SubprocessError):
        return None


def _command() -> str:
    exe = Path(sys.executable)
    try:
        exe_s = str(exe.relative_to(Path.cwd()))
    except ValueError:
        exe_s = str(exe)
    return shlex.join([exe_s, *sys.argv])


def _pct(v) -> str:
    return "–" if v is None or (isinstance(v, float) and not math.isfinite(v)) else f"{100 * v:.1f}"


def _row3(s: dict[str, Any]) -> list[str]:
    return [_pct(s["tapvid3d"][k]) for k in KEYS_3D] + [_pct(s["tapvid"][k]) for k in KEYS_2D]


def markdown(doc: dict[str, Any]) -> str:
    """``track.md`` from the ``track.json`` document."""
    mach, st = doc["machine"], doc["settings"]
    lines = [
        "# Point tracking: D3D-PT against the baselines, depth-shift ablation, speed and memory",
        "",
        "Written by `benchmarks/track.py` in one run:",
        "",
        "```",
        doc["command"],
        "```",
        "",
        f"{doc['timestamp']}, commit `{doc.get('git_commit') or 'unknown'}`. Machine: {mach['cpu']} "
        f"({mach['cores']} cores, {mach['memory_gb']} GB), {mach['system']}, CPU only, {mach['threads']} "
        f"threads; torch {mach['torch']}. Load average at start / end: "
        f"{' '.join(f'{x:.1f}' for x in doc['loadavg_start'])} / "
        f"{' '.join(f'{x:.1f}' for x in doc['loadavg_end'])} (other jobs make timings noisy). "
        f"Total {doc['seconds']:.0f} s.",
        "",
        "Weights:",
        "",
    ]
    for pair, by_variant in doc["ablation_weights"].items():
        for v, w in by_variant.items():
            init = (w["config"] or {}).get("depth_init", "?")
            path = Path(w["safetensors"])
            path = path.relative_to(REPO) if path.is_relative_to(REPO) else path
            lines.append(f"- {pair} / {v} (depth_init {init}): `{path}` sha256 `{w['safetensors_sha256']}`")
    if st.get("quick"):
        lines += [
            "",
            "**Quick development run** (fewer frames, queries and a smaller memory clip): not results.",
        ]
    for data, note in doc["datasets"].items():
        if note != "evaluated":
            lines += ["", f"**{data}: {note}.**"]
    syn = doc["protocol"]
    proto_text = "Protocol of `gsdit eval tracking` (gsdit/eval/tracking_runner.py). "
    if "synth" in doc["main"]:
        proto_text += (
            f"Held-out synthetic set: seeds {syn['synth_seeds']}, {syn['synth_frames']} frames at "
            f"{syn['synth_size']}², exact ground truth. "
        )
    if "rgbd" in doc["main"]:
        proto_text += (
            "RGB-D: the 7-Scenes recording as clips of 24 frames at 640×480, ground truth from sensor depth "
            "and poses. "
        )
    proto_text += (
        f"{syn['num_queries']} query pixels per video from frame 0; 3D = TAPVid-3D with median scaling, "
        "2D = TAP-Vid on a 256² raster. `track s/video`: tracking time per video (same run, same machine)."
    )
    lines += [
        "",
        "## A. Accuracy (×100)",
        "",
        proto_text,
        "",
        "| data | method | 3D AJ | 3D APD | 3D OA | 2D AJ | 2D <δ avg | 2D OA | videos | track s/video |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for data, by_method in doc["main"].items():
        for method, s in by_method.items():
            cells = " | ".join(_row3(s))
            lines.append(
                f"| {data} | {method} | {cells} | {s['videos']} | {s['track_seconds_per_video']:.2f} |"
            )
    lines += [
        "",
        "## B. Depth-shift ablation (×100; headline: 3D AJ)",
        "",
        "Per weight pair (both variants trained the same way; `shipped` = the weights of section A), the "
        "same predictor with the D3D-PT weights and with the RGB-D RAFT ablation's weights (depth "
        "concatenated to RGB at the encoders); the shift is applied to the depth the tracker receives only, "
        "the ground truth stays exact. Conditions: "
        + "; ".join(f"**{c}** — {t}" for c, t in doc["ablation_conditions"].items())
        + f" (fixed seeds, `SHIFT_SEED = {SHIFT_SEED}`). Δ: change of 3D AJ against the clean depth. "
        "The unscaled 3D AJ cannot forgive `rescaled` by construction (shown as a check).",
        "",
        "",
        "Summary, 3D AJ d3dpt − rgbd_raft per pair and depth (positive: the loosely coupled model leads):",
        "",
        "| pair | data | " + " | ".join(CONDITIONS) + " |",
        "|---|---|" + "---|" * len(CONDITIONS),
    ]
    for pair, by_data in doc["ablation"].items():
        for data, by_variant in by_data.items():
            gaps = []
            for cond in CONDITIONS:
                a, b = (by_variant[v][cond]["tapvid3d"]["average_jaccard"] for v in VARIANTS)
                gaps.append("–" if a is None or b is None else f"{100 * (a - b):+.1f}")
            lines.append(f"| {pair} | {data} | " + " | ".join(gaps) + " |")
    lines += [
        "",
        "| pair | data | variant | depth | 3D AJ | Δ 3D AJ | 3D APD | 3D OA | 2D AJ | 2D <δ avg | 2D OA "
        "| 3D AJ unscaled | track s/video |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for pair, by_data in doc["ablation"].items():
        for data, by_variant in by_data.items():
            for variant, by_cond in by_variant.items():
                clean = by_cond["clean"]["tapvid3d"]["average_jaccard"]
                for cond, s in by_cond.items():
                    aj = s["tapvid3d"]["average_jaccard"]
                    delta = "" if cond == "clean" or None in (aj, clean) else f"{100 * (aj - clean):+.1f}"
                    r = _row3(s)
                    lines.append(
                        f"| {pair} | {data} | {variant} | {cond} | {r[0]} | {delta} | {' | '.join(r[1:])} | "
                        f"{_pct(s['tapvid3d_unscaled']['average_jaccard'])} | "
                        f"{s['track_seconds_per_video']:.2f} |"
                    )
    sm = doc.get("speed_memory")
    lines += ["", "## C. Speed and memory", ""]
    if sm is None or "skipped" in sm:
        lines.append(f"Skipped ({(sm or {}).get('skipped', 'not run')}).")
    else:
        H, W = sm["size"]
        lines += [
            f"Dense tracks of every pixel of frame 0 of a {H}×{W} clip ({sm['clip']}), each measurement in a "
            f"fresh process with {sm['threads']} thread(s). `full`: `make_tracker(...).track(0)` returning "
            "`Tracks`; `stream`: `D3DPTPredictor.iter_track` with each batch dropped. Peak = resident-set "
            "high-water mark during tracking (inputs already loaded). `peak − I/O` subtracts the input "
            "(frames + depth) and output (`Tracks`) arrays; `working` also subtracts the interpreter and "
            "libraries (RSS before the inputs were loaded). The output arrays fill up batch by batch, so "
            "when the peak comes early `peak − I/O` understates the working memory; the `stream` rows "
            "measure it directly. `setup` = building the tracker (d3dpt: loading the weights); s/frame "
            "counts tracking only.",
            "",
            "| method | mode | frames | s/frame | setup s | peak MB | inputs MB | outputs MB | peak − I/O MB "
            "| runtime MB | working MB |",
            "|---|---|---|---|---|---|---|---|---|---|---|",
        ]
        for m in sm["measurements"]:
            lines.append(
                f"| {m['method']} | {m['mode']} | {m['frames']} | {m['seconds_per_frame']:.3f} | "
                f"{m['setup_seconds']:.2f} | {m['peak_rss_mb']:.0f} | {m['inputs_mb']:.0f} | "
                f"{m['outputs_mb']:.0f} | {m['peak_minus_io_mb']:.0f} | {m['runtime_rss_mb']:.0f} | "
                f"{m['working_mb']:.0f} |"
            )
    lines += [
        "",
        "Files: `track.json` (all numbers), `track.png` (bars), `track-runs/*.json` (one protocol report per "
        "evaluation, with per-video numbers, same format as `gsdit eval tracking --json`).",
        "",
    ]
    return "\n".join(lines)


def plot(doc: dict[str, Any], path: Path) -> None:
    """``track.png``: 3D-AJ / 2D AJ per method and data set; 3D-AJ per depth condition per variant."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from gsdit.io.atomic import save_figure

    datasets = list(doc["main"])
    pairs = list(doc["ablation"])
    nr, nc = len(pairs), 1 + len(datasets)
    fig, axes = plt.subplots(nr, nc, figsize=(5.6 * nc, 4.2 * nr), squeeze=False)
    for r in range(1, nr):
        axes[r, 0].axis("off")
    ax = axes[0, 0]

    def val(v):
        return np.nan if v is None else 100 * v

    # 1. Main table: groups (data set, metric), one bar per method.
    groups = [(d, g) for d in datasets for g in ("tapvid3d", "tapvid")]
    x = np.arange(len(groups))
    width = 0.8 / len(MAIN_METHODS)
    for i, method in enumerate(MAIN_METHODS):
        ys = [val(doc["main"][d][method][g]["average_jaccard"]) for d, g in groups]
        bars = ax.bar(x + (i - (len(MAIN_METHODS) - 1) / 2) * width, ys, width, label=method, color=f"C{i}")
        ax.bar_label(bars, fmt="%.0f", fontsize=7)
    ax.set_xticks(x, [f"{d}\n{'3D-AJ' if g == 'tapvid3d' else '2D AJ'}" for d, g in groups])
    ax.set_ylim(0, 100)
    ax.set_ylabel("×100")
    ax.set_title("A. accuracy")
    ax.legend(fontsize=8)
    ax.grid(axis="y", alpha=0.3)
    # 2. Ablation: a row per weight pair, per data set; groups = depth condition, one bar per variant.
    for (r, pair), (k, data) in itertools.product(enumerate(pairs), enumerate(datasets)):
        ax = axes[r, 1 + k]
        x = np.arange(len(CONDITIONS))
        width = 0.8 / len(VARIANTS)
        res = doc["ablation"][pair][data]
        for i, variant in enumerate(VARIANTS):
            ys = [val(res[variant][c]["tapvid3d"]["average_jaccard"]) for c in CONDITIONS]
            off = (i - (len(VARIANTS) - 1) / 2) * width
            bars = ax.bar(x + off, ys, width, label=variant, color=f"C{i + 3}")
            ax.bar_label(bars, fmt="%.1f", fontsize=7)
        ax.set_xticks(x, list(CONDITIONS))
        ax.set_ylim(0, 100)
        ax.set_ylabel("3D-AJ ×100 (median scaling)")
        ax.set_title(f"B. depth shift · {pair} weights · {data}")
        ax.legend(fontsize=8)
        ax.grid(axis="y", alpha=0.3)
    fig.suptitle("benchmarks/track.py" + (" (quick development run)" if doc["settings"].get("quick") else ""))
    fig.tight_layout()
    save_figure(fig, path, dpi=110)


def _write_outputs(doc: dict[str, Any], out: Path) -> None:
    from gsdit.io.atomic import atomic_path

    doc = portable_paths(jsonable(doc), REPO)  # committed results name no machine's folders
    with atomic_path(out / "track.json") as tmp:
        Path(tmp).write_text(json.dumps(doc, indent=1) + "\n")
    with atomic_path(out / "track.md") as tmp:
        Path(tmp).write_text(markdown(doc))
    plot(doc, out / "track.png")


# ---------------------------------------------------------------------------------------------------------
# Command line
# ---------------------------------------------------------------------------------------------------------


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument(
        "--weights-d3dpt", default=str(REPO / "weights" / "d3dpt-cpu-small"), help="D3D-PT weights"
    )
    ap.add_argument(
        "--weights-rgbd", default=str(REPO / "weights" / "rgbd-raft-cpu-small"), help="RGB-D RAFT"
    )
    ap.add_argument(
        "--ablation-pair",
        nargs=3,
        action="append",
        default=[],
        metavar=("NAME", "D3DPT", "RGBD"),
        help="another pair of weights (trained the same way) for the depth-shift ablation; repeatable",
    )
    ap.add_argument("--data", nargs="+", choices=DATA, default=list(DATA), help="data sets of sections A, B")
    ap.add_argument("--videos", type=int, default=None, help="evaluate only the first N videos of each set")
    ap.add_argument("--skip-memory", action="store_true", help="skip the speed and memory section (C)")
    ap.add_argument("--threads", type=int, default=os.cpu_count() or 1, help="torch/OpenCV threads")
    ap.add_argument("--out", type=Path, default=ROOT, help="results folder")
    ap.add_argument("--render-only", action="store_true", help="re-render track.md/png from track.json")
    ap.add_argument("--quick", action="store_true", help=argparse.SUPPRESS)  # development: tiny settings
    ap.add_argument("--worker", default=None, help=argparse.SUPPRESS)  # one measurement of section C
    args = ap.parse_args(argv)
    if args.worker is not None:
        print(json.dumps(_worker(json.loads(args.worker))))
        return

    from gsdit.core.seeds import (
        BENCHMARK_SYNTH_FRAMES,
        BENCHMARK_SYNTH_SEEDS,
        BENCHMARK_SYNTH_SIZE,
        EVAL_NUM_QUERIES,
    )
    from gsdit.errors import InputError
    from gsdit.eval.videos import default_rgbd_path
    from gsdit.utils.progress import console, make_progress

    out: Path = args.out
    if args.render_only:
        doc = json.loads((out / "track.json").read_text())
        _write_outputs(doc, out)
        console.print(f"re-rendered {out}/track.md and track.png")
        return
    if args.videos is not None and args.videos < 1:
        raise InputError(f"--videos must be >= 1, got {args.videos}")
    if args.threads < 1:
        raise InputError(f"--threads must be >= 1, got {args.threads}")
    import cv2
    import torch

    torch.set_num_threads(args.threads)
    cv2.setNumThreads(args.threads)
    # 1. What is run: weights (checked before anything is spent), data sets, settings.
    pairs = {SHIPPED: {"d3dpt": args.weights_d3dpt, "rgbd_raft": args.weights_rgbd}}
    for name, w_d3dpt, w_rgbd in args.ablation_pair:
        if name in pairs or not name.replace("-", "").replace("_", "").isalnum():
            raise InputError(f"--ablation-pair name {name!r} is taken or not a plain name (letters, -, _)")
        pairs[name] = {"d3dpt": w_d3dpt, "rgbd_raft": w_rgbd}
    pair_rec = {pair: {v: _weights_record(w) for v, w in ws.items()} for pair, ws in pairs.items()}
    for recs in pair_rec.values():
        for v, rec in recs.items():
            got = (rec["config"] or {}).get("variant")
            if got != v:
                raise InputError(f"{rec['path']} holds variant {got!r}, expected {v!r}")
    rgbd = default_rgbd_path()
    datasets = {d: "evaluated" if d in args.data else "not requested (--data)" for d in DATA}
    if "rgbd" in args.data and not rgbd.is_dir():
        datasets["rgbd"] = f"skipped: no RGB-D data at {rgbd}"
    n_synth = args.videos or len(BENCHMARK_SYNTH_SEEDS)
    doc: dict[str, Any] = {
        "format": "gsdit-bench-track",
        "version": 2,
        "command": _command(),
        "cwd": str(Path.cwd()),
        "timestamp": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "git_commit": _git_commit(),
        "machine": _machine(args.threads),
        "loadavg_start": list(os.getloadavg()),
        "weights": pair_rec[SHIPPED],
        "ablation_weights": pair_rec,
        "datasets": datasets,
        "settings": {
            "data": list(args.data),
            "videos": args.videos,
            "quick": args.quick,
            "skip_memory": args.skip_memory,
        },
        "protocol": {
            "synth_seeds": f"{BENCHMARK_SYNTH_SEEDS[0]}..{BENCHMARK_SYNTH_SEEDS[n_synth - 1]}",
            "synth_frames": QUICK["frames"] if args.quick else BENCHMARK_SYNTH_FRAMES,
            "synth_size": QUICK["size"] if args.quick else BENCHMARK_SYNTH_SIZE,
            "num_queries": QUICK["num_queries"] if args.quick else EVAL_NUM_QUERIES,
            "scaling_3d": "median",
            "predictor": "D3DPTPredictor defaults (CPU: batch_size 2, float32, init_stride 4, model iters)",
        },
        "ablation_conditions": dict(CONDITION_TEXT),
        "ablation_parameters": {
            "noise_sigma": NOISE_SIGMA,
            "rescale": RESCALE,
            "frame_jitter": FRAME_JITTER,
            "blur_sigma_px": BLUR_SIGMA,
            "seed": SHIFT_SEED,
        },
    }
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    with make_progress() as progress:
        # 2. A + B: accuracy through the protocol.
        acc = run_accuracy(args, pairs, [d for d, s in datasets.items() if s == "evaluated"], out, progress)
        doc.update(main=acc["main"], ablation=acc["ablation"], run_files=acc["run_files"])
        # 3. C: speed and memory in fresh processes.
        if args.skip_memory:
            doc["speed_memory"] = {"skipped": "--skip-memory"}
        else:
            size = QUICK["memory_size"] if args.quick else MEMORY_SIZE
            lengths = QUICK["memory_frames"] if args.quick else MEMORY_FRAMES
            doc["speed_memory"] = run_speed_memory(args.weights_d3dpt, args.threads, size, lengths, progress)
    doc["seconds"] = time.perf_counter() - t0
    doc["loadavg_end"] = list(os.getloadavg())
    # 4. D: the records.
    _write_outputs(doc, out)
    console.print(f"wrote {out}/track.json, track.md, track.png in {doc['seconds']:.0f} s")


if __name__ == "__main__":
    from gsdit.errors import InputError

    try:
        main()
    except InputError as e:
        sys.exit(f"error: {e}")
