"""Rasterizer speed: the numba CPU backend against the readable torch twin, on dense and real scenes.

    .venv/bin/python benchmarks/render.py            # ~2-4 min on 2 cores
    .venv/bin/python benchmarks/render.py --quick    # fewer repeats, no cold-compile measurement

Scenes (one process, every backend on the same arrays):

1. ``depth-HxW`` for 320×512 and 480×854: one Gaussian per pixel of a synthetic depth map (a tilted
   plane and three spheres, colours from a stripe/checker pattern), lifted to 3D with σ = 0.6·z/f
   (isotropic, ~0.6 px on screen), opacity 0.9, seen from a camera rotated 5° about the vertical axis
   through the point (0, 0, 3) m and shifted by (0.1, −0.05, 0) m.
2. ``depth-320x512-4-references``: what a 4-reference field (:mod:`gsdit.field.multi`) draws at one
   time — the 320×512 scene in 4 slightly moved copies, each pixel's point kept by one copy (its owner)
   and by a second copy for 10 % of the pixels (1.1× the Gaussians of one reference).
3. ``garden``: the real Mip-NeRF 360 garden point cloud (``../shared/data/garden/test_garden.npz``,
   138,766 points) in camera 0, at its native 648×420. Gaussians are isotropic with σ = 0.6 × the mean
   distance to the 3 nearest neighbours (scipy cKDTree), clipped to [0.2, 5] px at the point's depth, and
   opacity 0.9. Skipped when the file is absent.

For each scene: cpu ms/frame (median of repeats after warm-up, all numba threads), twin ms/frame (fewer
repeats, one torch thread by default: see ``--twin-threads``), their ratio, and the cpu–twin difference.
The cpu kernels' first-call time in this process (a load from numba's on-disk cache when one exists)
and, unless ``--quick``, a cold compile in a fresh subprocess with an empty cache are reported
separately. Writes ``benchmarks/results/render.json``, a bar plot ``render.png`` and the cpu rendering
of the garden ``render_garden.png``. Timings are wall-clock and noisy where other work shares the
cores. Structured as functions so that further sections (e.g. a
real-data PSNR) can be added to :func:`run` and :func:`main`.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

try:
    import gsdit  # noqa: F401
except ImportError:  # running from a checkout without `pip install -e .`
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np
import torch

from gsdit.io.atomic import atomic_path, save_figure
from gsdit.render import rasterize

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT.parent / "shared" / "data"
RESULTS = ROOT / "benchmarks" / "results"
GARDEN = DATA / "garden" / "test_garden.npz"

Scene = dict[str, Any]  # keyword arguments of gsdit.render.rasterize


# ----------------------------------------------------------------------------------------------------
# Scenes
# ----------------------------------------------------------------------------------------------------
def make_depth_scene(height: int, width: int, k: float = 0.6, rot_deg: float = 5.0) -> Scene:
    """One Gaussian per pixel of a synthetic depth map, seen from a slightly moved camera."""
    f = 0.9 * width
    K = np.array([[f, 0.0, width / 2], [0.0, f, height / 2], [0.0, 0.0, 1.0]])
    i, j = np.mgrid[0:height, 0:width].astype(np.float64) + 0.5
    xn, yn = (j - K[0, 2]) / f, (i - K[1, 2]) / f
    depth = 4.0 / (1.0 + 0.8 * yn + 0.2 * xn)  # a tilted plane (floor-like towards the bottom)
    rays = np.stack([xn, yn, np.ones_like(xn)], -1)
    for centre, radius in (((-0.6, 0.1, 2.5), 0.5), ((0.5, -0.2, 3.0), 0.7), ((0.1, 0.3, 2.0), 0.3)):
        c = np.asarray(centre)
        b, dd, cc = rays @ c, (rays * rays).sum(-1), c @ c - radius**2
        disc = b * b - dd * cc
        t = (b - np.sqrt(np.maximum(disc, 0.0))) / dd
        depth = np.where((disc > 0) & (t > 0) & (t < depth), t, depth)
    points = (rays * depth[..., None]).reshape(-1, 3)
    checker = (np.floor(j / 16) + np.floor(i / 16)) % 2
    colors = np.stack([0.5 + 0.4 * np.sin(j / 23.0), 0.3 + 0.5 * checker, i / height], -1).reshape(-1, 3)
    a = np.deg2rad(rot_deg)
    R = np.array([[np.cos(a), 0.0, np.sin(a)], [0.0, 1.0, 0.0], [-np.sin(a), 0.0, np.cos(a)]])
    pivot = np.array([0.0, 0.0, 3.0])
    means = (points - pivot) @ R.T + pivot + np.array([0.1, -0.05, 0.0])
    f32 = np.float32
    return dict(
        means=means.astype(f32),
        colors=np.clip(colors, 0, 1).astype(f32),
        opacities=np.full(len(means), 0.9, f32),
        scales=(k * means[:, 2] / f).astype(f32),
        K=K,
        width=width,
        height=height,
        background=np.zeros(3, f32),
    )


def make_multi_reference_scene(height: int, width: int, refs: int = 4, overlap: float = 0.1) -> Scene:
    """What a multi-reference field draws at one time: ``refs`` copies of the depth scene (each as if
    reprojected from another reference frame: a small rigid motion of its own), of which each pixel's
    surface point is kept in one copy (the owner, chosen at random) and in a second one with probability
    ``overlap`` (points near ownership boundaries that two references both keep)."""
    base = make_depth_scene(height, width)
    n = len(base["means"])
    rng = np.random.default_rng(0)
    owner = rng.integers(0, refs, n)
    second = np.where(rng.random(n) < overlap, (owner + 1 + rng.integers(0, refs - 1, n)) % refs, -1)
    parts = {k: [] for k in ("means", "colors", "opacities", "scales")}
    for r in range(refs):
        keep = (owner == r) | (second == r)
        a = np.deg2rad(0.2 * r)
        R = np.array([[np.cos(a), 0.0, np.sin(a)], [0.0, 1.0, 0.0], [-np.sin(a), 0.0, np.cos(a)]])
        parts["means"].append((base["means"][keep] @ R.T + 0.002 * r).astype(np.float32))
        for k in ("colors", "opacities", "scales"):
            parts[k].append(base[k][keep])
    return {**base, **{k: np.concatenate(v) for k, v in parts.items()}}


def load_garden(path: Path = GARDEN) -> Scene | None:
    """The garden point cloud in camera 0 with kNN-sized isotropic Gaussians, or None if absent."""
    if not path.exists():
        return None
    from scipy.spatial import cKDTree

    d = np.load(path)
    w2c, K = d["viewmats"][0].astype(np.float64), d["Ks"][0].astype(np.float64)
    pts = d["means3d"].astype(np.float64)
    dist, _ = cKDTree(pts).query(pts, k=4)  # the point itself, then its 3 nearest neighbours
    cam = pts @ w2c[:3, :3].T + w2c[:3, 3]
    z = np.maximum(cam[:, 2], 1e-6)
    px = K[0, 0] / z  # pixels per metre at the point's depth
    sigma = np.clip(0.6 * dist[:, 1:].mean(1), 0.2 / px, 5.0 / px)
    f32 = np.float32
    return dict(
        means=cam.astype(f32),
        colors=(d["colors"] / 255.0).astype(f32),
        opacities=np.full(len(cam), 0.9, f32),
        scales=sigma.astype(f32),
        K=K,
        width=int(d["width"]),
        height=int(d["height"]),
        background=np.ones(3, f32),
    )


# ----------------------------------------------------------------------------------------------------
# Timing
# ----------------------------------------------------------------------------------------------------
def time_backend(scene: Scene, backend: str, repeats: int, warmup: int = 1) -> dict[str, Any]:
    """Median and min wall time of ``rasterize`` over ``repeats`` calls after ``warmup`` calls."""
    for _ in range(warmup):
        rasterize(**scene, backend=backend)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        rasterize(**scene, backend=backend)
        times.append(time.perf_counter() - t0)
    return dict(
        backend=backend,
        repeats=repeats,
        median_ms=1e3 * statistics.median(times),
        min_ms=1e3 * min(times),
        times_ms=[round(1e3 * t, 3) for t in times],
    )


def first_call_seconds() -> float:
    """Time of the first cpu render in this process (JIT compile, or a load from numba's disk cache)."""
    t0 = time.perf_counter()
    rasterize(**make_depth_scene(32, 48), backend="cpu")
    return time.perf_counter() - t0


def cold_compile_seconds() -> float:
    """Time of the first cpu render in a fresh process with an empty numba cache (a true compile)."""
    code = (
        "import sys, time; sys.path.insert(0, sys.argv[1]); from benchmarks.render import make_depth_scene;"
        "from gsdit.render import rasterize; scene = make_depth_scene(32, 48); t0 = time.perf_counter();"
        "rasterize(**scene, backend='cpu'); print(time.perf_counter() - t0)"
    )
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        cmd = [sys.executable, "-c", code, str(ROOT)]
        out = subprocess.run(cmd, env=env, capture_output=True, text=True, check=True)
    return float(out.stdout.strip().splitlines()[-1])


def compare(scene: Scene) -> dict[str, dict[str, float]]:
    """Per output: the largest absolute cpu–twin difference and the fraction of pixels above 1e-4.

    A few pixels can differ by up to ~α·T where a fragment sits on the 1/255 or the 1e-4 threshold and
    float32 rounding decides it differently; the twin in float32 and in float64 differ the same way."""
    a, b = rasterize(**scene, backend="cpu"), rasterize(**scene, backend="torch")
    out = {}
    for k in ("rgb", "alpha", "depth"):
        err = np.abs(getattr(a, k) - getattr(b, k))
        err = err.max(-1) if err.ndim == 3 else err
        out[k] = dict(max=float(err.max()), frac_above_1e4=float(np.mean(err > 1e-4)))
    return out


def bench_scene(name: str, scene: Scene, cpu_repeats: int, twin_repeats: int) -> dict[str, Any]:
    cpu = time_backend(scene, "cpu", cpu_repeats, warmup=2)
    twin = time_backend(scene, "torch", twin_repeats, warmup=0)
    return dict(
        scene=name,
        width=scene["width"],
        height=scene["height"],
        n_gaussians=int(len(scene["means"])),
        cpu=cpu,
        twin=twin,
        speedup=twin["median_ms"] / cpu["median_ms"],
        cpu_vs_twin=compare(scene),
    )


# ----------------------------------------------------------------------------------------------------
# Reporting
# ----------------------------------------------------------------------------------------------------
def environment() -> dict[str, Any]:
    import numba

    return dict(
        python=platform.python_version(),
        machine=platform.machine(),
        processor=platform.processor(),
        cpu_count=os.cpu_count(),
        numba=numba.__version__,
        numba_threads=numba.get_num_threads(),
        numba_threading_layer=_threading_layer(),
        torch=torch.__version__,
        torch_threads=torch.get_num_threads(),
        load_average=list(os.getloadavg()) if hasattr(os, "getloadavg") else None,
    )


def _threading_layer() -> str | None:
    import numba

    try:
        return numba.threading_layer()
    except ValueError:  # no parallel kernel has run yet
        return None


def print_table(results: dict[str, Any]) -> None:
    rows = [
        (
            r["scene"],
            f"{r['width']}x{r['height']}",
            f"{r['n_gaussians']:,}",
            f"{r['cpu']['median_ms']:.1f}",
            f"{r['twin']['median_ms']:.0f}",
            f"{r['speedup']:.0f}x",
            f"{r['cpu_vs_twin']['rgb']['max']:.1e}",
            f"{100 * r['cpu_vs_twin']['rgb']['frac_above_1e4']:.3f}%",
        )  # fmt: skip
        for r in results["scenes"]
    ]
    header = ("scene", "size", "gaussians", "cpu ms", "twin ms", "twin/cpu", "rgb max diff", "px > 1e-4")
    try:
        from rich.console import Console
        from rich.table import Table

        table = Table(title="gsdit.render: ms per frame (median)")
        for h in header:
            table.add_column(h, justify="right")
        for row in rows:
            table.add_row(*row)
        Console(width=max(120, Console().width)).print(table)
    except ImportError:
        print(" | ".join(header))
        for row in rows:
            print(" | ".join(row))
    compile_info = results["compile"]
    print(
        f"cpu first call in this process: {compile_info['first_call_s']:.2f} s; "
        f"cold compile: {compile_info.get('cold_compile_s', float('nan')):.2f} s"
    )


def save_plot(results: dict[str, Any], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = [f"{r['scene']}\n{r['n_gaussians'] / 1e3:.0f}K" for r in results["scenes"]]
    cpu = [r["cpu"]["median_ms"] for r in results["scenes"]]
    twin = [r["twin"]["median_ms"] for r in results["scenes"]]
    x = np.arange(len(names))
    fig, ax = plt.subplots(figsize=(7, 4))
    bars_cpu = ax.bar(x - 0.2, cpu, 0.4, label="cpu (numba)")
    ax.bar(x + 0.2, twin, 0.4, label="torch twin")
    ax.bar_label(bars_cpu, fmt="%.0f", fontsize=8)
    ax.set_yscale("log")
    ax.set_xticks(x, names)
    ax.set_ylabel("ms per frame (median, log scale)")
    ax.set_title(f"gsdit.render on {results['environment']['cpu_count']} CPU cores")
    ax.legend()
    fig.tight_layout()
    save_figure(fig, path, dpi=120)


def save_image(scene: Scene, path: Path) -> None:
    from PIL import Image

    rgb = rasterize(**scene, backend="cpu").rgb
    with atomic_path(path) as tmp:
        Image.fromarray((np.clip(rgb, 0, 1) * 255 + 0.5).astype(np.uint8)).save(tmp)


# ----------------------------------------------------------------------------------------------------
# Real data: frame 0 of the 7-Scenes recording rendered into the real cameras of frames 1..95
# ----------------------------------------------------------------------------------------------------
RGBD = Path(__file__).resolve().parents[2] / "shared" / "data" / "rgbd-7scenes"


def rgbd_novel_views(path: Path = RGBD) -> dict[str, Any] | None:
    """PSNR over covered pixels and coverage (alpha > 0.5) of frame 0's field seen from camera k."""
    from gsdit.camera import Trajectory
    from gsdit.eval.image import psnr
    from gsdit.field import from_reference_frame, render_field
    from gsdit.io.rgbd import load_rgbd_folder

    if not path.exists():
        return None
    clip = load_rgbd_folder(path)
    field = from_reference_frame(clip.frames, clip.depth, clip.K, clip.c2w, reference=0)
    ks = np.arange(1, clip.num_frames)
    traj = Trajectory(c2w=clip.c2w[ks], time=ks.astype(float), mode="global", name="rgbd")
    t0 = time.perf_counter()
    video = render_field(field, traj, src_c2w=clip.c2w, backend="cpu")
    seconds = time.perf_counter() - t0
    rows = []
    for i, k in enumerate(ks):
        covered = video.alpha[i] > 0.5
        baseline = np.linalg.norm(clip.c2w[k, :3, 3] - clip.c2w[0, :3, 3])
        value = psnr(video.rgb[i], clip.frames[k] / 255.0, mask=covered) if covered.any() else float("nan")
        rows.append(
            dict(frame=int(k), psnr=float(value), coverage=float(covered.mean()), baseline_m=float(baseline))
        )
    p = np.array([r["psnr"] for r in rows])
    c = np.array([r["coverage"] for r in rows])
    return dict(
        data=os.path.relpath(path, ROOT),  # no machine folders in committed results
        frames=[int(ks[0]), int(ks[-1])],
        frame20=rows[19],
        psnr_mean=float(np.nanmean(p)),
        coverage_mean=float(c.mean()),
        render_ms_per_frame=1000 * seconds / len(ks),
        per_frame=rows,
    )


def save_rgbd_outputs(rgbd: dict[str, Any], out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = rgbd["per_frame"]
    with atomic_path(out / "render_rgbd.csv") as tmp:
        tmp.write_text(
            "frame,psnr_db,coverage,baseline_m\n"
            + "".join(
                f"{r['frame']},{r['psnr']:.4f},{r['coverage']:.4f},{r['baseline_m']:.4f}\n" for r in rows
            )
        )
    fig, ax = plt.subplots(figsize=(8, 4))
    f = [r["frame"] for r in rows]
    ax.plot(f, [r["psnr"] for r in rows], color="tab:blue", label="PSNR over covered pixels")
    ax.axhline(22, color="tab:blue", ls=":", lw=1)
    ax.set_xlabel("target frame k (frame 0 rendered into camera k)")
    ax.set_ylabel("PSNR (dB)", color="tab:blue")
    ax2 = ax.twinx()
    ax2.plot(f, [r["coverage"] for r in rows], color="tab:orange", label="coverage")
    ax2.set_ylabel("coverage", color="tab:orange")
    ax2.set_ylim(0, 1)
    ax.set_title("7-Scenes: novel views of frame 0 in the real cameras")
    fig.tight_layout()
    save_figure(fig, out / "render_rgbd.png", dpi=120)


# ----------------------------------------------------------------------------------------------------
# Driver
# ----------------------------------------------------------------------------------------------------
def run(quick: bool = False, twin_threads: int = 1, rgbd: bool = True) -> dict[str, Any]:
    cpu_repeats, twin_repeats = (5, 1) if quick else (15, 3)
    torch.set_num_threads(twin_threads)
    load_before = list(os.getloadavg()) if hasattr(os, "getloadavg") else None
    results: dict[str, Any] = dict(compile=dict(first_call_s=first_call_seconds()), twin_threads=twin_threads)
    if not quick:
        results["compile"]["cold_compile_s"] = cold_compile_seconds()
    scenes = [(f"depth-{h}x{w}", make_depth_scene(h, w)) for h, w in ((320, 512), (480, 854))]
    scenes.append(("depth-320x512-4-references", make_multi_reference_scene(320, 512)))
    garden = load_garden()
    if garden is not None:
        scenes.append(("garden", garden))
    else:
        results["skipped"] = [f"garden: {GARDEN} not found"]
    results["scenes"] = [bench_scene(name, scene, cpu_repeats, twin_repeats) for name, scene in scenes]
    results["environment"] = environment()
    results["environment"]["load_average_before"] = load_before
    results["_garden_scene"] = garden
    if rgbd:
        real = rgbd_novel_views()
        if real is None:
            results.setdefault("skipped", []).append(f"rgbd: {RGBD} not found")
        else:
            results["rgbd"] = real
    return results


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer repeats, no cold-compile measurement")
    parser.add_argument("--out", type=Path, default=RESULTS, help="folder for render.json/.png")
    parser.add_argument(
        "--twin-threads", type=int, default=1,
        help="torch threads for the twin (default 1: its thousands of small ops stall when a second "
        "thread must wait for a shared core)",
    )  # fmt: skip
    parser.add_argument("--no-rgbd", action="store_true", help="skip the 7-Scenes novel-view check")
    args = parser.parse_args(argv)

    results = run(quick=args.quick, twin_threads=args.twin_threads, rgbd=not args.no_rgbd)
    garden = results.pop("_garden_scene")
    results["command"] = " ".join([".venv/bin/python", "benchmarks/render.py", *(argv or sys.argv[1:])])
    results["date"] = time.strftime("%Y-%m-%d %H:%M:%S")
    args.out.mkdir(parents=True, exist_ok=True)
    with atomic_path(args.out / "render.json") as tmp:
        tmp.write_text(json.dumps(results, indent=2) + "\n")
    save_plot(results, args.out / "render.png")
    if garden is not None:
        save_image(garden, args.out / "render_garden.png")
    if "rgbd" in results:
        save_rgbd_outputs(results["rgbd"], args.out)
        r = results["rgbd"]
        print(
            f"7-Scenes frame 0 -> frames {r['frames'][0]}..{r['frames'][1]}: PSNR {r['psnr_mean']:.2f} dB "
            f"(frame 20: {r['frame20']['psnr']:.2f} dB, coverage {r['frame20']['coverage']:.3f}), "
            f"mean coverage {r['coverage_mean']:.3f}"
        )
    print_table(results)
    print(f"wrote {args.out / 'render.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
