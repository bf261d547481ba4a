"""GS-DiT training pairs of real clips: how much of the guidance is hole, frame by frame.

    .venv/bin/python benchmarks/dit_pairs.py            # the three DAVIS clips (~2-5 min on 2 cores)

Each DAVIS-2016 clip of ``../shared/data`` (the first 49 frames, centre-cropped to 320×512) becomes a pair
through :func:`gsdit.dit.pairs.build_clip_pair` — the function ``gsdit dit pairs --clips`` runs per clip —
with the default options: the field of frame 0's dense 3D tracks from the shipped D3D-PT, rendered along
the clip's own cameras. DAVIS ships no depth: the depth is the *mask-layered depth* of
``benchmarks/fields.py`` (its ``davis()`` function, reused: background on a ramp from 12 m at the top to
6 m at the bottom, the object mask at 4 m), as no depth model can be downloaded here. The former pairs
(``--field-from depth``, per-frame depth lifting) run beside them as the baseline.

A pixel is a hole where the render's coverage α < 0.5 (``coverage.npz``). Reported per clip: the hole
fraction at frame 0, the middle frame (24) and the last (48), its maximum, its Spearman rank correlation
with time, and whether it grows (last > frame 0 and a positive correlation). Writes
``benchmarks/results/dit_pairs.json`` (every frame's hole fraction), ``dit_pairs.md`` (the table, with
the command) and ``dit_pairs.png`` (video and guidance at frames 0, 24, 48).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "benchmarks"))

from fields import DATA, DAVIS, T_DAVIS, davis  # noqa: E402  (the mask-layered DAVIS depth, reused)

from gsdit.dit.pairs import ClipArrays, PairOptions, build_clip_pair  # noqa: E402
from gsdit.io.atomic import atomic_path  # noqa: E402
from gsdit.io.contact_sheet import save_contact_sheet  # noqa: E402
from gsdit.io.video import read_video  # noqa: E402

RESULTS = REPO / "benchmarks" / "results"
FPS = 24.0  # DAVIS frame rate


def spearman(x: np.ndarray, y: np.ndarray) -> float | None:
    """Spearman's rank correlation (average ranks for ties); None when either is constant."""

    def ranks(a):
        a = np.asarray(a, np.float64)
        order = np.argsort(a, kind="stable")
        r = np.empty(len(a))
        r[order] = np.arange(len(a))
        for v in np.unique(a):  # ties share their mean rank
            r[a == v] = r[a == v].mean()
        return r

    rx, ry = ranks(x), ranks(y)
    if rx.std() == 0 or ry.std() == 0:
        return None
    return float(np.corrcoef(rx, ry)[0, 1])


def clip_stats(frac: list[float]) -> dict:
    h = np.asarray(frac)
    T = len(h)
    rho = spearman(np.arange(T), h)
    return {
        "frame0": float(h[0]),
        "middle": float(h[T // 2]),
        "last": float(h[-1]),
        "max": float(h.max()),
        "argmax": int(h.argmax()),
        "mean": float(h.mean()),
        "spearman_t": rho,
        "grows": bool(h[-1] > h[0] and rho is not None and rho > 0),
        "nondecreasing_steps": float(np.mean(np.diff(h) >= -0.005)),
    }


def run(out_root: Path) -> dict:
    res = {"clips": {}}
    rows = []
    for seq in DAVIS:
        rgb, depth, K, _ = davis(seq)
        row = {}
        for label, opts in (
            ("tracks", PairOptions(frames=T_DAVIS, size="320x512")),
            ("depth", PairOptions(frames=T_DAVIS, size="320x512", field_from="depth")),
        ):
            t0 = time.perf_counter()
            rec = build_clip_pair(ClipArrays(seq, rgb, K, FPS, depth=depth), out_root / label, opts)
            secs = time.perf_counter() - t0
            row[label] = {
                "hole_fraction": rec["hole_fraction"],
                "stats": clip_stats(rec["hole_fraction"]),
                "seconds": secs,
                "field": rec["field"],
            }
            print(f"[dit_pairs] {seq} {label}: {row[label]['stats']} in {secs:.0f} s", flush=True)
        res["clips"][seq] = row
        guide, _ = read_video(out_root / "tracks" / seq / "guidance.mp4")
        rows += [(f"{seq} video", rgb), (f"{seq} guidance", guide)]
    res["_rows"] = rows
    return res


def _p(x: float) -> str:
    return f"{100 * x:.1f} %"


def _rho(x: float | None) -> str:
    return "— (constant)" if x is None else f"{x:.2f}"


def markdown(res: dict) -> str:
    L = ["# GS-DiT pairs of DAVIS clips: hole fraction of the guidance", ""]
    L += [f"Command: `{res['command']}`", ""]
    L += [
        f"Machine: {res['machine']}. Data and protocol: the docstring of benchmarks/dit_pairs.py (49 frames, "
        "320×512, mask-layered depth of benchmarks/fields.py, frame 0's D3D-PT tracks, the clip's own "
        "cameras; hole = coverage α < 0.5). s: wall-clock seconds per pair (tracking, render, writing), on "
        "2 cores shared with other jobs.",
        "",
        "| clip | field | frame 0 | frame 24 | frame 48 | max (frame) | Spearman ρ(t) | grows | s |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for seq, row in res["clips"].items():
        for label, name in (
            ("tracks", "frame 0's D3D-PT tracks (default)"),
            ("depth", "depth lifting (former)"),
        ):
            s = row[label]["stats"]
            grows = "yes" if s["grows"] else "no"
            L.append(
                f"| {seq} | {name} | {_p(s['frame0'])} | {_p(s['middle'])} | {_p(s['last'])} | "
                f"{_p(s['max'])} ({s['argmax']}) | {_rho(s['spearman_t'])} | {grows} | "
                f"{row[label]['seconds']:.0f} |"
            )
    L += ["", "Hole fraction every 8th frame (default field):", ""]
    idx = list(range(0, T_DAVIS, 8))
    L += ["| clip | " + " | ".join(str(t) for t in idx) + " |", "|" + " --- |" * (len(idx) + 1)]
    for seq, row in res["clips"].items():
        h = row["tracks"]["hole_fraction"]
        L.append(f"| {seq} | " + " | ".join(_p(h[t]) for t in idx) + " |")
    return "\n".join(L)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", type=Path, default=RESULTS)
    ap.add_argument(
        "--keep", type=Path, default=None, help="keep the pairs in this folder (default: a temp dir)"
    )
    args = ap.parse_args(argv)
    if not (DATA / "davis2016").is_dir():
        raise SystemExit(f"dit_pairs.py: needs ../shared/data/davis2016 ({DATA} is absent)")
    cmd = " ".join(
        [".venv/bin/python", "benchmarks/dit_pairs.py", *(argv if argv is not None else sys.argv[1:])]
    )
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        res = run(args.keep or Path(tmp))
        rows = res.pop("_rows")
        args.out.mkdir(parents=True, exist_ok=True)
        save_contact_sheet(
            args.out / "dit_pairs.png", rows, frame_indices=[0, T_DAVIS // 2, T_DAVIS - 1], thumb_width=160
        )
    res["command"] = cmd
    res["machine"] = {"cpu": platform.processor() or platform.machine(), "cores": os.cpu_count()}
    res["seconds"] = time.perf_counter() - t0
    with atomic_path(args.out / "dit_pairs.json") as tmp:
        tmp.write_text(json.dumps(res, indent=1) + "\n")
    with atomic_path(args.out / "dit_pairs.md") as tmp:
        tmp.write_text(markdown(res) + "\n")
    print(markdown(res))


if __name__ == "__main__":
    main()
