"""Training pairs of the ``small-cpu`` GS-DiT: own-camera + novel-view synthetic pairs, timed, holes counted.

    python benchmarks/dit_small_data.py --out ~/.cache/gsdit/dit-small/pairs --num 300 --novel 300

Own-camera pairs: :func:`gsdit.dit.pairs.build_synth_pairs` (``field_from="tracks"``, seeds from
DIT_PAIRS_BASE_SEED). Novel-view pairs: :func:`gsdit.dit.synth_novel.build_synth_novel_pairs` (arcball
15–35°, seeds from DIT_PAIRS_BASE_SEED + 500,000). Writes OUT/../pairs_stats.json: wall times and the hole
fraction (render alpha < 0.5) per frame, averaged over the novel pairs and over the first own-camera scenes.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from gsdit.camera import make_trajectory
from gsdit.core.seeds import DIT_PAIRS_BASE_SEED
from gsdit.dit.pairs import build_synth_pairs
from gsdit.dit.synth_novel import build_synth_novel_pairs, hole_fraction
from gsdit.field import from_tracks, render_field
from gsdit.synth import make_scene, render_scene
from gsdit.synth.groundtruth import dense_tracks


def own_camera_holes(n: int, frames: int, height: int, width: int) -> np.ndarray:  # [n, T]
    """Hole fraction per frame of the first ``n`` own-camera scenes (the render build_synth_pairs writes)."""
    out = []
    for i in range(n):
        scene = make_scene(seed=DIT_PAIRS_BASE_SEED + i, num_frames=frames, height=height, width=width)
        r = render_scene(scene)
        field = from_tracks(dense_tracks(scene, query_frame=0), r.rgb, K=scene.K)
        traj = make_trajectory("static", frames, field.K, width, height)
        out.append(hole_fraction(render_field(field, traj).alpha))
    return np.stack(out)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", required=True)
    ap.add_argument("--num", type=int, default=300)
    ap.add_argument("--novel", type=int, default=300)
    ap.add_argument("--frames", type=int, default=17)
    ap.add_argument("--height", type=int, default=64)
    ap.add_argument("--width", type=int, default=96)
    a = ap.parse_args()
    out = Path(a.out).expanduser()
    stats: dict = {"frames": a.frames, "height": a.height, "width": a.width}
    t0 = time.time()
    holes = []
    build_synth_novel_pairs(
        out,
        a.novel,
        a.frames,
        a.height,
        a.width,
        on_pair=lambda i, info: holes.append(info["hole_fraction"]),
    )
    stats["novel"] = dict(num=a.novel, seconds=time.time() - t0)
    if holes:
        h = np.stack(holes)
        stats["novel"].update(
            hole_fraction_per_frame=h.mean(0).round(4).tolist(), hole_fraction=float(h.mean())
        )
    print(json.dumps(stats), flush=True)
    t0 = time.time()
    build_synth_pairs(out, a.num, a.frames, a.height, a.width, field_from="tracks")
    stats["own_camera"] = dict(num=a.num, seconds=time.time() - t0)
    h = own_camera_holes(min(20, a.num), a.frames, a.height, a.width)
    stats["own_camera"].update(
        hole_fraction_per_frame=h.mean(0).round(4).tolist(),
        hole_fraction=float(h.mean()),
        holes_scenes=len(h),
    )
    (out.parent / "pairs_stats.json").write_text(json.dumps(stats, indent=2) + "\n")
    print(json.dumps(stats), flush=True)


if __name__ == "__main__":
    main()
