"""Turn a checkpoint of the small-VAE trainer (``gsdit.dit.train_vae``: RUN/config.json +
RUN/checkpoints/step-N/model.safetensors) into a diffusers ``AutoencoderKLCogVideoX`` folder.

    .venv/bin/python benchmarks/snapshot_vae_checkpoint.py --run /tmp/gs/vae_L32 --out ~/.cache/gsdit/vae-snap

Used when the small-cpu GS-DiT has to be trained before the VAE run has shipped its final weights: the
newest intact checkpoint (or ``--step``) is loaded strictly into the architecture of RUN/config.json
(``block_channels``, ``layers_per_block``, ``latent_channels``, ``norm_groups``, ``size``) and saved with
``save_pretrained`` (safetensors). Writes OUT/snapshot.json (run, step, the run's last logged val PSNR).
"""

from __future__ import annotations

import argparse
import csv
import json
from pathlib import Path

from safetensors.torch import load_file


def main() -> None:
    from diffusers import AutoencoderKLCogVideoX

    ap = argparse.ArgumentParser()
    ap.add_argument("--run", type=Path, required=True)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--step", type=int, default=None)
    a = ap.parse_args()
    cfg = json.loads((a.run / "config.json").read_text())
    ckpts = sorted((a.run / "checkpoints").glob("step-*"))
    if a.step is not None:
        ckpts = [c for c in ckpts if c.name == f"step-{a.step:07d}"]
    ckpt = next(c for c in reversed(ckpts) if (c / "state.json").is_file())
    n = len(cfg["block_channels"])
    vae = AutoencoderKLCogVideoX(
        in_channels=3,
        out_channels=3,
        down_block_types=("CogVideoXDownBlock3D",) * n,
        up_block_types=("CogVideoXUpBlock3D",) * n,
        block_out_channels=tuple(cfg["block_channels"]),
        latent_channels=int(cfg["latent_channels"]),
        layers_per_block=int(cfg["layers_per_block"]),
        norm_num_groups=int(cfg["norm_groups"]),
        temporal_compression_ratio=4,
        sample_height=int(cfg["size"][0]),
        sample_width=int(cfg["size"][1]),
    )
    vae.load_state_dict(load_file(str(ckpt / "model.safetensors")), strict=True)
    a.out.expanduser().mkdir(parents=True, exist_ok=True)
    vae.save_pretrained(a.out.expanduser(), safe_serialization=True)
    rows = list(csv.DictReader((a.run / "train_log.csv").open()))
    val = [r for r in rows if r.get("val_psnr_db") not in (None, "")]
    info = dict(run=str(a.run), checkpoint=ckpt.name, state=json.loads((ckpt / "state.json").read_text()))
    info["last_logged"] = val[-1] if val else None
    (a.out.expanduser() / "snapshot.json").write_text(json.dumps(info, indent=2) + "\n")
    print(json.dumps(info))


if __name__ == "__main__":
    main()
