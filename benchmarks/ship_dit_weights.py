"""Copy a finished GS-DiT run's ``final/`` into ``weights/NAME`` (the full pipeline folder) for shipping.

    python benchmarks/ship_dit_weights.py --run ~/.cache/gsdit/runs/small-cpu-1 --name gsdit-dit-cpu-small

The folder is the GS-DiT checkpoint layout (gsdit/dit/README.md, "Checkpoint format"): ``gsdit.json``,
``model_index.json``, ``transformer/`` and the run base's ``vae/`` (the small VAE with the measured
``scaling_factor``), ``text_encoder/``, ``tokenizer/``, ``scheduler/``. ``gsdit.json``'s ``base_model``
(a path inside the run folder) is replaced by the VAE the run was given. Beside it go the run's
``config.yaml`` (as ``train_config.yaml``, with the home folder as ``~`` and repository paths relative),
``train_log.csv``, ``loss_curve.png`` and ``final_eval.json``. ``--sampling-steps`` /
``--sampling-guidance-scale`` record the sampler the model card recommends in ``gsdit.json``
(``gsdit generate`` and ``demo --generate`` use it when their ``--steps`` / ``--guidance-scale`` are left
out). The copy is loaded back with
:func:`gsdit.dit.generate.load_pipeline` and must stay under 50 MB.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import shutil
from pathlib import Path

import yaml

from gsdit.dit.checkpoint import read_meta, write_meta
from gsdit.errors import InputError
from gsdit.utils.jsonable import portable_paths

ROOT = Path(__file__).resolve().parents[1] / "weights"


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--run", type=Path, required=True)
    ap.add_argument("--name", required=True)
    ap.add_argument("--out", type=Path, default=ROOT)
    ap.add_argument(
        "--sampling-steps", type=int, help="denoising steps the model card recommends (gsdit.json)"
    )
    ap.add_argument("--sampling-guidance-scale", type=float, help="CFG weight the model card recommends")
    a = ap.parse_args(argv)
    run = a.run.expanduser()
    final = run / "final"
    if not (final / "model_index.json").is_file():
        raise InputError(f"{run}: no final/model_index.json (is the run finished with a full pipeline?)")
    dst = a.out / a.name
    if dst.exists():
        shutil.rmtree(dst)
    shutil.copytree(final, dst)
    for f in dst.glob("*/config.json"):  # diffusers records the run folder it loaded from: meaningless here
        doc = json.loads(f.read_text())
        if doc.pop("_name_or_path", None) is not None:
            f.write_text(json.dumps(doc, indent=2, sort_keys=True) + "\n")
    cfg = yaml.safe_load((run / "config.yaml").read_text())
    meta = read_meta(dst)
    meta = dataclasses.replace(meta, base_model=portable_paths(cfg.get("vae_path"), ROOT.parent))
    if a.sampling_steps is not None or a.sampling_guidance_scale is not None:
        meta = dataclasses.replace(
            meta, sampling_steps=a.sampling_steps, sampling_guidance_scale=a.sampling_guidance_scale
        )
    write_meta(dst, meta)
    read_meta(dst)  # the recommendation is checked as every reader checks it
    # the resolved config with this machine's folders written portably (~, relative to the repository)
    shipped_cfg = portable_paths(cfg, ROOT.parent)
    (dst / "train_config.yaml").write_text(yaml.safe_dump(shipped_cfg, sort_keys=False))
    shutil.copyfile(run / "logs" / "train_log.csv", dst / "train_log.csv")
    for f in ("loss_curve.png", "final_eval.json"):
        if (run / f).is_file():
            shutil.copyfile(run / f, dst / f)
    from gsdit.dit.generate import load_pipeline

    load_pipeline(dst, device="cpu")
    size = sum(p.stat().st_size for p in dst.rglob("*") if p.is_file())
    if size > 50 * 2**20:
        raise SystemExit(f"{dst}: {size / 2**20:.1f} MB > 50 MB")
    print(f"wrote {dst} ({size / 2**20:.1f} MB)")


if __name__ == "__main__":
    main()
