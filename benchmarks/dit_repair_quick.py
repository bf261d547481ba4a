"""Quick repair check of a small GS-DiT on held-out synthetic scenes (seeds 0..999), arcball protocol.

    OMP_NUM_THREADS=1 python benchmarks/dit_repair_quick.py --dit weights/gsdit-dit-cpu-small \\
        --seeds 0,1,2,3 --directions left,up-right --steps 25 --out benchmarks/results/dit_repair_quick.json

For each (seed, direction): the scene of :func:`gsdit.synth.dataset.sequence_scene` at the checkpoint's
size (17 frames), its frame-0 field from exact dense tracks rendered along ``arcball:DIR:30``
(:func:`gsdit.dit.synth_novel.novel_view_pair`), the true novel view ray-cast from the same cameras, and
the GS-DiT video generated from the render (empty prompt, no CFG). PSNR against the truth of the guidance,
of OpenCV's Telea inpainting of its holes (per frame), of the generated video and of the VAE's own
reconstruction of the truth (the ceiling of anything decoded by this VAE), over hole pixels (render
alpha < 0.5), covered pixels and all pixels, pooled over frames 1..F−1 (frame 0 is the reference view and
has no holes). A contact sheet (guidance | Telea | generated | VAE reconstruction of the truth | truth,
middle frame of each case) is written beside the JSON.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
import torch

from gsdit.core.seeds import EVAL_SEEDS
from gsdit.dit.synth_novel import novel_view_pair


def psnr_mask(a: np.ndarray, b: np.ndarray, mask: np.ndarray) -> float:
    """PSNR (dB, images in [0, 1]) over the pixels of ``mask`` [..., H, W] (all channels)."""
    if not mask.any():
        return float("nan")
    d = (a.astype(np.float64) - b.astype(np.float64))[mask]
    return float(10 * np.log10(1.0 / max(np.mean(d**2), 1e-12)))


def telea(video: np.ndarray, holes: np.ndarray) -> np.ndarray:  # [T, H, W, 3] float in [0, 1]
    """OpenCV Telea inpainting of each frame's hole pixels (radius 3), the classical baseline."""
    import cv2

    out = [
        cv2.inpaint(f, m.astype(np.uint8), 3, cv2.INPAINT_TELEA) for f, m in zip(video, holes, strict=True)
    ]
    return np.stack(out).astype(np.float32) / 255.0


@torch.no_grad()
def vae_roundtrip(vae, video: np.ndarray) -> np.ndarray:  # [T, H, W, 3] float in [0, 1]
    from gsdit.dit.guidance import frames_to_tensor

    x = frames_to_tensor(video)[None].movedim(1, 2)  # [1, 3, T, H, W]
    z = vae.encode(x).latent_dist.mode()
    y = vae.decode(z).sample[0].movedim(0, 1).movedim(1, -1)  # [T, H, W, 3]
    return ((y.clamp(-1, 1) + 1) / 2).numpy()


def main() -> None:
    from gsdit.dit.generate import load_pipeline

    ap = argparse.ArgumentParser()
    ap.add_argument("--dit", required=True)
    ap.add_argument("--seeds", default="0,1,2,3")
    ap.add_argument("--directions", default="left,up-right")
    ap.add_argument("--degrees", type=float, default=30.0)
    ap.add_argument("--steps", type=int, default=25)
    ap.add_argument("--frames", type=int, default=17)
    ap.add_argument("--out", required=True)
    a = ap.parse_args()
    seeds = [int(s) for s in a.seeds.split(",")]
    assert all(s in EVAL_SEEDS for s in seeds), "held-out seeds only (0..999)"
    pipe = load_pipeline(a.dit, device="cpu")
    pipe.set_progress_bar_config(disable=True)
    cfg = pipe.transformer.config
    sf = pipe.vae_scale_factor_spatial
    h, w = cfg.sample_height * sf, cfg.sample_width * sf
    t0 = time.time()
    cases, sheet = [], []
    kinds = ("guidance", "telea", "generated", "vae_ceiling")
    sums = {k: {"hole": [], "covered": [], "all": []} for k in kinds}
    for seed in seeds:
        for d in a.directions.split(","):
            truth, guide, alpha, _ = novel_view_pair(seed, a.frames, h, w, d, a.degrees)
            gen = pipe(
                guide,
                prompt="",
                num_inference_steps=a.steps,
                guidance_scale=1.0,
                generator=torch.Generator().manual_seed(seed),
            ).frames[0]
            gen = np.clip(gen, 0, 1)
            tr = truth.astype(np.float32) / 255.0
            videos = {
                "guidance": guide.astype(np.float32) / 255.0,
                "telea": telea(guide, alpha < 0.5),
                "generated": gen,
                "vae_ceiling": vae_roundtrip(pipe.vae, truth),
            }
            hole = np.broadcast_to((alpha < 0.5)[..., None], tr.shape).copy()
            hole[0] = False
            later = np.zeros_like(hole)
            later[1:] = True
            masks = {"hole": hole, "covered": later & ~hole, "all": later}
            row = {"seed": seed, "direction": d, "hole_fraction": float((alpha[1:] < 0.5).mean())}
            for k, v in videos.items():
                row[k] = {m: psnr_mask(v, tr, mk) for m, mk in masks.items()}
                for m, mk in masks.items():  # pooled squared error over all cases
                    sums[k][m].append((float(((v - tr) ** 2)[mk].sum()), int(mk.sum())))
            cases.append(row)
            print(json.dumps(row), flush=True)
            mid = a.frames // 2
            names = ("guidance", "telea", "generated", "vae_ceiling")
            sheet.append(np.concatenate([videos[k][mid] for k in names] + [tr[mid]], axis=1))
    pooled = {
        k: {
            m: float(10 * np.log10(sum(n for _, n in v) / max(sum(s for s, _ in v), 1e-12)))
            for m, v in d.items()
        }
        for k, d in sums.items()
    }
    res = dict(
        dit=a.dit,
        protocol=dict(
            seeds=seeds,
            directions=a.directions.split(","),
            trajectory=f"arcball:DIR:{a.degrees:g}",
            field="frame-0 exact dense tracks",
            frames=a.frames,
            size=[h, w],
            steps=a.steps,
            guidance_scale=1.0,
            prompt="",
            pixels="frames 1..F-1; hole = render alpha < 0.5",
        ),
        pooled_psnr=pooled,
        cases=cases,
        seconds=time.time() - t0,
    )
    out = Path(a.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(res, indent=2) + "\n")
    import imageio.v3 as iio

    img = (np.concatenate(sheet, axis=0) * 255).round().astype(np.uint8)
    iio.imwrite(out.with_suffix(".png"), np.kron(img, np.ones((2, 2, 1), np.uint8)))
    print(json.dumps(pooled, indent=2))


if __name__ == "__main__":
    main()
