"""Copy a finished tracker run into ``weights/`` (safetensors + JSON + loss curve + log) for shipping.

    .venv/bin/python benchmarks/ship_tracker_weights.py --run ../runs/d3dpt --name d3dpt-cpu-small
    .venv/bin/python benchmarks/ship_tracker_weights.py --run ../runs/rgbd_raft --name rgbd-raft-cpu-small

The weights are re-saved through :func:`gsdit.tracking.weights.save_weights` after a strict load, so a
shipped file always loads; the run's training log and loss curve go beside them as NAME.train_log.csv
and NAME.loss_curve.png. The model card (weights/README.md) is written by hand from these files.
"""

from __future__ import annotations

import argparse
import json
import shutil
from pathlib import Path

from gsdit.errors import InputError
from gsdit.tracking.weights import load_weights, save_weights, weight_paths

ROOT = Path(__file__).resolve().parents[1] / "weights"


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--run", type=Path, required=True, help="finished run folder (has final.safetensors)")
    ap.add_argument("--name", required=True, help="weight name in weights/ (e.g. d3dpt-cpu-small)")
    ap.add_argument("--out", type=Path, default=ROOT)
    a = ap.parse_args(argv)
    final = a.run / "final"
    if not weight_paths(final)[0].is_file():
        raise InputError(f"{a.run}: no final.safetensors (is the run finished?)")
    model = load_weights(final)
    meta = json.loads(weight_paths(final)[1].read_text())["meta"]
    meta["run"] = str(a.run)
    st, js = save_weights(model, a.out / a.name, meta=meta)
    shutil.copyfile(a.run / "train_log.csv", a.out / f"{a.name}.train_log.csv")
    shutil.copyfile(a.run / "loss_curve.png", a.out / f"{a.name}.loss_curve.png")
    print(f"wrote {st} ({st.stat().st_size / 2**20:.1f} MB), {js}, train log and loss curve")


if __name__ == "__main__":
    main()
