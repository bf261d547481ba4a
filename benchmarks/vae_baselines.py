"""Reference points for the VAE's held-out PSNR: what linear codes and plain blurs reach on the same clips.

    .venv/bin/python benchmarks/vae_baselines.py --out benchmarks/results/vae_baselines.json

On the held-out scenes 0..15 (:func:`gsdit.dit.vae_data.eval_clip`, 17 frames at 64×96, the clips of the
VAE's eval.json) it measures, in dB on [0, 1]:

- **PCA of 4×4×4 blocks** (frames 1..16 in 4 groups of 4, non-overlapping 4×4 pixels, 192 values per block)
  keeping k components, fitted on 40 training-range scenes (seeds 2,000,000 + i): the best *linear* code with
  the VAE's compression ×4×4×4 and k latent channels per block;
- **PCA of 1×4×4 blocks** (per frame, no temporal compression) with 16 components;
- **PCA of 2×2×2 and 2×4×4 blocks** (frames in pairs): the linear bound of a VAE trained with
  ``temporal=2`` (2 blocks: ×2 spatial, ×2 temporal; 3 blocks: ×4 spatial);
- **box blurs**: the k×k block mean of each frame, upsampled by repetition (3 values per k×k pixels).

They say how hard the 28 dB target is on these renders: textures at nearly one pixel per cell.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from gsdit.dit.vae_data import render_clip


def _blocks(v: np.ndarray, pt: int, ps: int) -> np.ndarray:  # [T,H,W,3] -> [N, pt*ps*ps*3]
    T, H, W, _ = v.shape
    v = v.reshape(T // pt, pt, H // ps, ps, W // ps, ps, 3).transpose(0, 2, 4, 1, 3, 5, 6)
    return v.reshape(-1, pt * ps * ps * 3)


def _psnr(a: np.ndarray, b: np.ndarray) -> float:
    return float(10 * np.log10(1.0 / np.mean((np.clip(a, 0, 1) - b) ** 2)))


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", type=Path, default=None, help="JSON to write (default: print only)")
    a = ap.parse_args(argv)
    train = [render_clip(2_000_000 + i, 17, 64, 96)[1:].astype(np.float64) / 255 for i in range(40)]
    test = [render_clip(s, 17, 64, 96)[1:].astype(np.float64) / 255 for s in range(16)]
    out: dict[str, float] = {}
    for pt, ps, ks in ((4, 4, (16, 32, 64, 96)), (1, 4, (16,)), (2, 2, (8, 12, 16)), (2, 4, (32, 48))):
        P = np.concatenate([_blocks(v, pt, ps) for v in train])
        mu = P.mean(0)
        _, _, Vt = np.linalg.svd(P - mu, full_matrices=False)
        for k in ks:
            B = Vt[:k]
            vals = [_psnr((Q - mu) @ B.T @ B + mu, Q) for Q in (_blocks(v, pt, ps) for v in test)]
            out[f"pca_{pt}x{ps}x{ps}_k{k}_db"] = round(float(np.mean(vals)), 2)
    for k in (2, 4, 8):
        vals = []
        for v in test:
            T, H, W, _ = v.shape
            m = v.reshape(T, H // k, k, W // k, k, 3).mean((2, 4))
            vals.append(_psnr(m.repeat(k, 1).repeat(k, 2), v))
        out[f"box_blur_{k}x{k}_db"] = round(float(np.mean(vals)), 2)
    print(json.dumps(out, indent=1))
    if a.out:
        a.out.write_text(
            json.dumps({"seeds": "0..15", "frames": "1..16 of 17", "size": [64, 96], **out}, indent=1)
        )


if __name__ == "__main__":
    main()
