"""Copy a finished VAE run (``gsdit train vae``) into ``weights/`` for shipping.

    .venv/bin/python benchmarks/ship_vae_weights.py --run RUN --name gsdit-vae-cpu-small

The VAE is loaded with ``AutoencoderKLCogVideoX.from_pretrained`` and saved again (safetensors, diffusers
layout) as ``weights/NAME/``, so a shipped folder always loads; the run's ``eval.json``, ``train_log.csv``
and ``loss_curve.png`` go beside it as ``NAME.eval.json``, ``NAME.train_log.csv`` and
``NAME.loss_curve.png``. The model card (``weights/NAME.md``) is written by hand from these files.
"""

from __future__ import annotations

import argparse
import json
import shutil
from pathlib import Path

from gsdit.errors import InputError
from gsdit.io.atomic import atomic_dir

ROOT = Path(__file__).resolve().parents[1] / "weights"


def main(argv: list[str] | None = None) -> None:
    from diffusers import AutoencoderKLCogVideoX

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--run", type=Path, required=True, help="finished run folder (has vae/ and eval.json)")
    ap.add_argument("--name", required=True, help="folder name in weights/ (e.g. gsdit-vae-cpu-small)")
    ap.add_argument("--out", type=Path, default=ROOT)
    a = ap.parse_args(argv)
    run = a.run.expanduser()
    files = {"eval.json": "eval.json", "train_log.csv": "train_log.csv", "loss_curve.png": "loss_curve.png"}
    if not (run / "vae" / "config.json").is_file() or not all((run / f).is_file() for f in files):
        raise InputError(
            f"{run}: not a finished VAE run (needs vae/, eval.json, train_log.csv, loss_curve.png)"
        )
    vae = AutoencoderKLCogVideoX.from_pretrained(run / "vae")
    with atomic_dir(a.out / a.name) as tmp:
        vae.save_pretrained(tmp, safe_serialization=True)
        cfg = json.loads((tmp / "config.json").read_text())
        cfg.pop("_name_or_path", None)  # the run folder it was loaded from: meaningless once shipped
        (tmp / "config.json").write_text(json.dumps(cfg, indent=2, sort_keys=True) + "\n")
    for src, suffix in files.items():
        shutil.copyfile(run / src, a.out / f"{a.name}.{suffix}")
    size = sum(p.stat().st_size for p in (a.out / a.name).iterdir())
    print(f"{a.out / a.name}: {sum(p.numel() for p in vae.parameters()):,} parameters, {size / 1e6:.1f} MB")


if __name__ == "__main__":
    main()
