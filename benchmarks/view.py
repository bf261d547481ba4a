"""Latency of a "look through" frame of ``gsdit view`` at 320×512, from the Python API.

    .venv/bin/python benchmarks/view.py            # ~30 s on 2 cores
    .venv/bin/python benchmarks/view.py -n 50

A synthetic scene of 320×512 (``gsdit.synth``, 8 frames, one Gaussian per pixel: 163,840) is lifted to a
field; a :class:`gsdit.view.app.ViewerApp` serves it on 127.0.0.1 (a free port, no browser). For an
arcball camera and the free viewer camera, at changing times, it measures per frame (median and p90 of
N after warm-up):

- ``render_ms``: ``app.look_through()`` (gsdit's rasterizer, the auto backend, the frame as ``gsdit
  render`` draws it);
- ``png_ms`` / ``jpeg_ms``: the image encoded as viser encodes it for the page (PNG, as the "Look through"
  panel sends it; JPEG for comparison);
- ``send_ms``: ``gui_image.image = frame`` (viser's encode and queueing of the message to the page);
- ``total_ms``: render + send, the server's share of the page's latency.

The ≤ 100 ms target of the issue is for the page (the browser's receive, decode and draw add to this);
it is measured in the browser by the end-to-end test. Writes ``benchmarks/results/view.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import socket
import statistics
import sys
import time
from pathlib import Path

try:
    import gsdit  # noqa: F401
except ImportError:  # running from a checkout without `pip install -e .`
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np
from viser._scene_api import _encode_image_binary

from gsdit.camera import make_trajectory
from gsdit.field import from_depth
from gsdit.io.atomic import atomic_path
from gsdit.synth import make_scene, render_scene, scene_clip
from gsdit.view.app import VIEWER, ViewerApp
from gsdit.view.sources import ViewSource

RESULTS = Path(__file__).resolve().parent / "results" / "view.json"


def _port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _ms(fn) -> float:
    t0 = time.perf_counter()
    fn()
    return 1000.0 * (time.perf_counter() - t0)


def _stats(xs: list[float]) -> dict:
    xs = sorted(xs)
    return {"median": statistics.median(xs), "p90": xs[int(0.9 * (len(xs) - 1))], "min": xs[0]}


def run(n: int, height: int = 320, width: int = 512, frames: int = 8) -> dict:
    scene = make_scene(seed=0, num_frames=frames, height=height, width=width)
    clip = scene_clip(scene, render_scene(scene))
    field = from_depth(clip.frames, clip.depth, clip.K)
    cam = make_trajectory("arcball:left:30", frames, clip.K, width, height, subject_depth=2.0)
    src = ViewSource(field, Path("/nonexistent-view-bench"), clip.fps, None, {"arcball-left-30": cam})
    app = ViewerApp(src, host="127.0.0.1", port=_port())
    out: dict = {"size": [height, width], "gaussians": field.num_gaussians, "n": n, "cameras": {}}
    try:
        for name in ("arcball-left-30", VIEWER):
            app.select_camera(name)
            if name == VIEWER:
                c2w = np.eye(4)
                c2w[:3, 3] = [0.05, -0.02, 0.0]
                app.set_viewer_camera(c2w)
            for _ in range(3):  # warm-up (numba kernels, caches)
                app.gui_image.image = app.look_through()
            rec: dict[str, list[float]] = {k: [] for k in ("render", "png", "jpeg", "send", "total")}
            for i in range(n):
                app.t = i % frames
                t0 = time.perf_counter()
                img = app.look_through()
                t1 = time.perf_counter()
                app.gui_image.image = img
                t2 = time.perf_counter()
                rec["render"].append(1000 * (t1 - t0))
                rec["send"].append(1000 * (t2 - t1))
                rec["total"].append(1000 * (t2 - t0))
                rec["png"].append(_ms(lambda img=img: _encode_image_binary(img, "png")))
                rec["jpeg"].append(_ms(lambda img=img: _encode_image_binary(img, "jpeg", jpeg_quality=90)))
            out["cameras"][name] = {f"{k}_ms": _stats(v) for k, v in rec.items()}
    finally:
        app.stop()
    out["machine"] = {
        "cpus": os.cpu_count(),
        "load_average_1min": os.getloadavg()[0],  # other work on the cores slows the rasterizer
        "python": platform.python_version(),
        "host": platform.node(),
    }
    return out


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-n", type=int, default=30, help="frames measured per camera")
    args = ap.parse_args(argv)
    res = run(args.n)
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(RESULTS) as tmp:
        tmp.write_text(json.dumps(res, indent=2) + "\n")
    for name, r in res["cameras"].items():
        print(
            f"view look-through {res['size'][0]}x{res['size'][1]} ({name}): "
            f"render {r['render_ms']['median']:.1f} ms + send (PNG) {r['send_ms']['median']:.1f} ms = "
            f"{r['total_ms']['median']:.1f} ms median of {res['n']} "
            f"(PNG encode {r['png_ms']['median']:.1f} ms, JPEG {r['jpeg_ms']['median']:.1f} ms) -> {RESULTS}"
        )


if __name__ == "__main__":
    main()
