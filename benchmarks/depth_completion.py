"""Depth completion (gsdit.depth.complete) on the real 7-Scenes RGB-D recording: error on hidden pixels.

    python benchmarks/depth_completion.py            # writes benchmarks/results/depth_completion.json (~10 s)

Frames 0, 8, ..., 88 of ``../shared/data/rgbd-7scenes``. In each frame we hide, among the pixels WITH a
sensor measurement, 5 % at random and every pixel of a 3-px band on both sides of a depth edge (4-neighbours
whose depths differ by more than 10 %), complete the depth (the sensor's own holes stay holes to fill too)
and compare with the hidden measurements: median absolute (m) and relative error, on all hidden pixels and
on the random / far-side-of-edge / near-side-of-edge subsets. The far side (band pixels deeper than the
midpoint of the local 7×7 depth range) is where sensor holes at boundaries lie: the projector's shadow.

Two scenarios: "sensor-like" hides the far side of the band only (the measured foreground stays, as a
sensor's boundary holes leave it), "both sides" hides the whole band (where the rule's preference for the
background is wrong on the near half by design). The Kinect depth is quantised (neighbours often hold the
very same millimetre value), so medians are often exactly 0: the mean and 90th percentile say more.

Fills compared: the rule of gsdit.depth.complete (as the pipeline runs it, without rgb, and with the
colour weights), the nearest measured pixel (Euclidean distance transform), and a plain mean of the valid
neighbours grown ring by ring; and a sweep of the rule's far-first ``radius``. Also the time per 640×480
frame of completing the real sensor holes.
"""

from __future__ import annotations

import json
import platform
import sys
import time
from pathlib import Path

try:
    import gsdit  # noqa: F401
except ImportError:  # running from a checkout without `pip install -e .`
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import cv2
import numpy as np
from scipy import ndimage

from gsdit.depth.complete import _complete_frame, complete_depth
from gsdit.io.rgbd import load_rgbd_folder

REPO = Path(__file__).resolve().parents[1]
DATA = REPO.parent / "shared" / "data" / "rgbd-7scenes"
OUT = REPO / "benchmarks" / "results" / "depth_completion.json"
COMMAND = "python benchmarks/depth_completion.py"
BAND = 3
EDGE_JUMP = 0.10
RANDOM_FRACTION = 0.05


def edge_band(d: np.ndarray, valid: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(band, far): valid pixels within BAND px of a depth edge, and those of them on the farther side."""
    edges = np.zeros(d.shape, bool)
    for a, b, sl_a, sl_b in (
        (d[:, :-1], d[:, 1:], (slice(None), slice(None, -1)), (slice(None), slice(1, None))),
        (d[:-1], d[1:], (slice(None, -1), slice(None)), (slice(1, None), slice(None))),
    ):
        both = valid[sl_a] & valid[sl_b]
        jump = both & (np.maximum(a, b) > (1 + EDGE_JUMP) * np.minimum(a, b))
        edges[sl_a] |= jump
        edges[sl_b] |= jump
    k = np.ones((2 * BAND + 1, 2 * BAND + 1), np.uint8)
    band = cv2.dilate(edges.astype(np.uint8), k).astype(bool) & valid
    dmax = ndimage.maximum_filter(np.where(valid, d, 0), size=7)
    dmin = -ndimage.maximum_filter(np.where(valid, -d, -np.inf), size=7)
    far = band & (d > 0.5 * (dmax + dmin))
    return band, far


def nearest_fill(d: np.ndarray) -> np.ndarray:
    valid = d > 0
    _, (iy, ix) = ndimage.distance_transform_edt(~valid, return_indices=True)
    return d[iy, ix]


def plain_mean_fill(d: np.ndarray) -> np.ndarray:
    out = d.copy()
    _complete_frame(out, None, edge=None, radius=0, sigma_color=None, median=False)
    return out


def errors(pred: np.ndarray, gt: np.ndarray) -> dict:
    e = np.abs(pred - gt)
    return {
        "median_abs_m": float(np.median(e)),
        "median_rel": float(np.median(e / gt)),
        "mean_abs_m": float(e.mean()),
        "p90_abs_m": float(np.percentile(e, 90)),
        "mean_rel": float((e / gt).mean()),
        "pixels": int(e.size),
    }


def run_scenario(depth, rgb, fills, both_sides: bool) -> dict:
    """Hide, complete and compare (module docstring) for every fill; errors per subset of hidden pixels."""
    rng = np.random.default_rng(0)
    preds = {k: [] for k in fills}
    gts, subsets = [], {"all": [], "random": [], "far side of edges": [], "near side of edges": []}
    for t in range(len(depth)):
        d = depth[t]
        valid = d > 0
        band, far = edge_band(d, valid)
        edge_hidden = band if both_sides else far
        rand = valid & (rng.random(d.shape) < RANDOM_FRACTION) & ~band
        hidden = rand | edge_hidden
        sub = np.where(hidden, 0, d).astype(np.float32)
        gts.append(d[hidden])
        subsets["all"].append(np.ones(hidden.sum(), bool))
        subsets["random"].append(rand[hidden])
        subsets["far side of edges"].append(far[hidden])
        subsets["near side of edges"].append((edge_hidden & ~far)[hidden])
        for name, fill in fills.items():
            preds[name].append(fill(sub, rgb[t])[hidden])
    gt = np.concatenate(gts)
    results = {}
    for name in fills:
        p = np.concatenate(preds[name])
        results[name] = {
            s: errors(p[np.concatenate(m)], gt[np.concatenate(m)])
            for s, m in subsets.items()
            if np.concatenate(m).any()
        }
    return results


def main() -> None:
    if not DATA.is_dir():
        sys.exit(f"real data not found at {DATA}")
    clip = load_rgbd_folder(DATA, stride=8)
    depth, rgb = clip.depth, clip.frames
    fills = {
        "gsdit": lambda d, c: complete_depth(d)[0],
        "gsdit with rgb": lambda d, c: complete_depth(d, c)[0],
        "nearest": lambda d, c: nearest_fill(d),
        "plain mean": lambda d, c: plain_mean_fill(d),
    }
    scenarios = {
        "sensor-like (random + far side of edges)": run_scenario(depth, rgb, fills, both_sides=False),
        "both sides of edges (random + whole band)": run_scenario(depth, rgb, fills, both_sides=True),
    }
    sweep = {f"radius {r}": (lambda d, c, r=r: complete_depth(d, radius=r)[0]) for r in (0, 2, 4, 8)}
    radius_sweep = run_scenario(depth, rgb, sweep, both_sides=False)
    # Time: completing the real sensor holes of each frame (as the pipeline does: without rgb; and with).
    complete_depth(depth[:1])
    t0 = time.perf_counter()
    _, mask = complete_depth(depth)
    ms = 1000 * (time.perf_counter() - t0) / len(depth)
    t0 = time.perf_counter()
    complete_depth(depth, rgb)
    ms_rgb = 1000 * (time.perf_counter() - t0) / len(depth)
    doc = {
        "command": COMMAND,
        "data": "../shared/data/rgbd-7scenes, frames 0, 8, ..., 88 (640x480)",
        "hidden": f"{RANDOM_FRACTION:.0%} of the valid pixels at random + a {BAND}-px band along depth edges "
        f"(>{EDGE_JUMP:.0%} jump between 4-neighbours): its far side (sensor-like), or both sides",
        "frames": len(depth),
        "sensor_hole_fraction": float(mask.mean()),
        "ms_per_frame": ms,
        "ms_per_frame_with_rgb": ms_rgb,
        "machine": f"{platform.processor() or platform.machine()}, {platform.system()}",
        "scenarios": scenarios,
        "radius_sweep (sensor-like, gsdit)": radius_sweep,
    }
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps(doc, indent=2) + "\n")
    for scen, results in [*scenarios.items(), ("radius sweep", radius_sweep)]:
        print(scen)
        for name, r in results.items():
            row = "  ".join(
                f"{s}: {v['median_abs_m'] * 1000:5.1f} mm {v['median_rel'] * 100:5.2f} % "
                f"(mean {v['mean_abs_m'] * 1000:5.1f} mm)"
                for s, v in r.items()
            )
            print(f"  {name:18s} {row}")
    print(f"holes {mask.mean():.3f}, {ms:.1f} ms per frame ({ms_rgb:.1f} with rgb)")
    print(f"-> {OUT.relative_to(REPO)}")


if __name__ == "__main__":
    main()
