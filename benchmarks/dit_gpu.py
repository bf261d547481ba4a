"""GS-DiT on a GPU at CogVideoX-2B size with random weights: training step, denoising step, pipeline memory.

    python benchmarks/dit_gpu.py             # CUDA, writes benchmarks/results/dit_gpu.json (~2-4 min, H100)
    python benchmarks/dit_gpu.py --dry-run   # CPU, tiny sizes: checks the code path, writes nothing

Never run in CI. Measures, at 49 × 320 × 512 (13 × 40 × 64 latents, 8 320 video + 226 text tokens):

1. the widened transformer (30 layers, 30 heads × 64, text dim 4096, patch 2, in_channels 16 → 32) equals
   the base transformer exactly in bf16 (the split patch projection of gsdit.dit.widen);
2. one training step as ``train_dit`` runs it (fp32 master weights, bf16 autocast, gradient checkpointing,
   AdamW): time and peak ``torch.cuda.max_memory_allocated``;
3. one denoising step of inference (bf16 weights, CFG batch of 2): time and peak memory;
4. the whole ``GSDiTPipeline`` (random T5-XXL encoder of 4.7B parameters built on the meta device and
   materialised in bf16 on the GPU, random CogVideoX VAE of the real shape) under: no offload, model CPU
   offload, model CPU offload + VAE tiling (+ VAE slicing), sequential CPU offload: peak memory and wall
   time, 2 steps.

Beside each measured peak it prints the estimate of ``gsdit.dit.memory_estimate`` for the same shapes
(parameter counts × bytes, activations traced on the meta device; ``gsdit dit memory`` prints them without
a GPU), and stores both in the JSON (``estimated_peak_gib``).
"""

from __future__ import annotations

import argparse
import contextlib
import copy
import json
import logging
import platform
import sys
import time
from pathlib import Path

try:
    import gsdit  # noqa: F401
except ImportError:  # running from a checkout without `pip install -e .`
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import torch

from gsdit.dit import memory_configs
from gsdit.dit.model import add_noise, diffusion_loss, gsdit_forward
from gsdit.dit.tiny import COGVIDEOX_2B_SCHEDULER, tiny_tokenizer
from gsdit.dit.widen import widen_patch_embed

log = logging.getLogger("dit_gpu")

# The published CogVideoX-2b configs (transformer/, vae/, text_encoder/config.json), written out in gsdit
TRANSFORMER_2B = memory_configs.TRANSFORMER_2B
VAE_2B = memory_configs.VAE_2B
T5_XXL = memory_configs.T5_V1_1_XXL
TINY = dict(
    transformer=dict(
        TRANSFORMER_2B,
        num_attention_heads=2,
        attention_head_dim=16,
        text_embed_dim=32,
        num_layers=2,
        time_embed_dim=16,
        max_text_seq_length=16,
        sample_width=8,
        sample_height=8,
        sample_frames=9,
    ),
    vae=dict(
        VAE_2B,
        block_out_channels=(8, 8, 8, 8),
        latent_channels=16,
        layers_per_block=1,
        norm_num_groups=2,
        sample_height=64,
        sample_width=64,
    ),
    t5=dict(T5_XXL, vocab_size=512, d_model=32, d_kv=8, d_ff=64, num_layers=1, num_heads=4),
    frames=9,
    height=64,
    width=64,
)


class Meter:
    """Wall time and peak CUDA memory of a block (GiB); on CPU only the time."""

    def __init__(self, device: torch.device):
        self.device = device
        self.time_s = 0.0
        self.peak_gib = None

    @contextlib.contextmanager
    def measure(self):
        cuda = self.device.type == "cuda"
        if cuda:
            torch.cuda.synchronize()
            torch.cuda.reset_peak_memory_stats()
        t0 = time.perf_counter()
        yield self
        if cuda:
            torch.cuda.synchronize()
            self.peak_gib = round(torch.cuda.max_memory_allocated() / 2**30, 3)
        self.time_s = round(time.perf_counter() - t0, 4)


def _allocated_gib(device) -> float | None:
    return round(torch.cuda.memory_allocated() / 2**30, 3) if device.type == "cuda" else None


def build_transformer(cfg: dict, device, dtype=torch.float32):
    from diffusers import CogVideoXTransformer3DModel

    with torch.device(device):
        tr = CogVideoXTransformer3DModel(**cfg)
    return tr.to(dtype)


def widen_exactness(base, device, lat, text_len, text_dim) -> dict:
    """torch.equal(base(z), widened([z, g])) in bf16 at full size."""

    wide = widen_patch_embed(copy.deepcopy(base), extra_channels=16)
    g = torch.Generator(device).manual_seed(0)
    z = torch.randn(1, *lat, generator=g, device=device, dtype=torch.bfloat16)
    guide = torch.randn(1, *lat, generator=g, device=device, dtype=torch.bfloat16) * 10
    text = torch.randn(1, text_len, text_dim, generator=g, device=device, dtype=torch.bfloat16)
    t = torch.tensor([500], device=device)
    with torch.no_grad():
        ref = base(z, text, t, return_dict=False)[0]
        out = gsdit_forward(wide, z, guide, text, t)
    res = dict(equal=bool(torch.equal(ref, out)), max_abs_diff=float((ref - out).abs().max()))
    del wide
    return res


def train_step(tr, device, lat, text_len, text_dim, steps: int, dry: bool) -> dict:
    """train_dit's step: fp32 master weights, bf16 autocast, gradient checkpointing, AdamW."""
    from diffusers import CogVideoXDDIMScheduler

    sched = CogVideoXDDIMScheduler(**COGVIDEOX_2B_SCHEDULER)
    tr.train()
    tr.enable_gradient_checkpointing()
    opt = torch.optim.AdamW(tr.parameters(), lr=3e-5, betas=(0.9, 0.95), weight_decay=1e-4)
    g = torch.Generator(device).manual_seed(1)
    x0 = torch.randn(1, *lat, generator=g, device=device)
    guide = torch.randn(1, *lat, generator=g, device=device)
    text = torch.randn(1, text_len, text_dim, generator=g, device=device)
    times, peaks, losses = [], [], []
    m = Meter(device)
    for _ in range(steps + 1):  # the first step warms up (and allocates the optimiser state)
        t = torch.randint(0, 1000, (1,), generator=g, device=device)
        noise = torch.randn(x0.shape, generator=g, device=device)
        a = sched.alphas_cumprod.to(device)[t]
        zt = add_noise(x0, noise, a)
        with m.measure():
            with torch.autocast(device.type, dtype=torch.bfloat16, enabled=not dry):
                pred = gsdit_forward(tr, zt, guide, text, t)
            loss = diffusion_loss(pred, x0, noise, zt, a, "v_prediction").mean()
            loss.backward()
            torch.nn.utils.clip_grad_norm_(tr.parameters(), 1.0)
            opt.step()
            opt.zero_grad(set_to_none=True)
        times.append(m.time_s)
        peaks.append(m.peak_gib)
        losses.append(float(loss))
    tr.disable_gradient_checkpointing()
    del opt
    return dict(
        warmup_time_s=times[0],
        time_s=times[1:],
        peak_mem_gib=max(p for p in peaks if p is not None) if device.type == "cuda" else None,
        losses=losses,
        precision="fp32 weights + bf16 autocast" if not dry else "fp32 (dry run)",
        gradient_checkpointing=True,
    )


def denoise_step(tr, device, lat, text_len, text_dim, dtype) -> dict:
    """One CFG denoising step (batch 2) in inference dtype."""

    tr.eval().to(dtype)
    g = torch.Generator(device).manual_seed(2)
    z = torch.randn(2, *lat, generator=g, device=device, dtype=dtype)
    guide = torch.randn(2, *lat, generator=g, device=device, dtype=dtype)
    text = torch.randn(2, text_len, text_dim, generator=g, device=device, dtype=dtype)
    t = torch.tensor([500, 500], device=device)
    m = Meter(device)
    times = []
    with torch.no_grad():
        for _ in range(3):
            with m.measure():
                out = gsdit_forward(tr, z, guide, text, t)
            times.append(m.time_s)
    return dict(
        warmup_time_s=times[0],
        time_s=times[1:],
        peak_mem_gib=m.peak_gib,
        finite=bool(torch.isfinite(out).all()),
    )


def build_t5(cfg: dict, device, dtype):
    """T5 encoder with random weights, built on the meta device, materialised on ``device`` in ``dtype``."""
    from transformers import T5Config, T5EncoderModel

    with torch.device("meta"):
        te = T5EncoderModel(T5Config.from_dict(dict(cfg)))
    te = te.to(dtype).to_empty(device=device)  # the dtype cast is free on meta: no fp32 copy is ever made
    g = torch.Generator(device).manual_seed(3)
    with torch.no_grad():
        for name, p in te.named_parameters():
            if "layer_norm" in name:
                p.fill_(1.0)
            else:
                p.copy_(
                    torch.randn(p.shape, generator=g, device=device, dtype=torch.float32).mul_(0.02).to(dtype)
                )
    return te.eval()


def pipeline_memory(tr, device, sizes: dict, dtype, dry: bool, modes: list[str]) -> dict:
    """Peak memory and wall time of the whole pipeline under each memory mode (2 denoising steps)."""
    import numpy as np
    from diffusers import AutoencoderKLCogVideoX, CogVideoXDDIMScheduler

    from gsdit.dit.pipeline import GSDiTPipeline  # imports diffusers (seconds)

    t0 = time.perf_counter()
    te = build_t5(sizes["t5"], device, dtype)
    t5_build_s = time.perf_counter() - t0
    with torch.device(device):
        vae = AutoencoderKLCogVideoX(**sizes["vae"])
    vae = vae.to(dtype).eval()
    widen_patch_embed(tr, extra_channels=16)
    tr.to(dtype).eval()
    n_t5 = sum(p.numel() for p in te.parameters())
    pipe = GSDiTPipeline(
        vae=vae,
        text_encoder=te,
        tokenizer=tiny_tokenizer(sizes["transformer"]["max_text_seq_length"]),
        transformer=tr,
        scheduler=CogVideoXDDIMScheduler(**COGVIDEOX_2B_SCHEDULER),
    )
    pipe.set_progress_bar_config(disable=True)
    video = np.random.default_rng(0).integers(
        0, 256, (sizes["frames"], sizes["height"], sizes["width"], 3), np.uint8
    )
    results = dict(t5_params=n_t5, t5_build_s=round(t5_build_s, 2), steps=2)
    for mode in modes:
        res: dict = {}
        try:
            pipe.disable_vae_tiling()
            pipe.disable_vae_slicing()
            if mode == "none":  # first: everything is still on the device
                pipe.to(device)
            else:
                pipe.remove_all_hooks()
                pipe.to("cpu")
                if device.type == "cuda":
                    torch.cuda.empty_cache()
            if mode == "none":
                pass
            elif device.type != "cuda":
                results[mode] = dict(skipped="needs CUDA")
                continue
            elif mode == "model_cpu_offload":
                pipe.enable_model_cpu_offload(device=device)
            elif mode == "model_cpu_offload+vae_tiling":
                pipe.enable_model_cpu_offload(device=device)
                pipe.enable_vae_tiling()
            elif mode == "model_cpu_offload+vae_tiling+vae_slicing":
                pipe.enable_model_cpu_offload(device=device)
                pipe.enable_vae_tiling()
                pipe.enable_vae_slicing()
            elif mode == "sequential_cpu_offload":
                pipe.enable_sequential_cpu_offload(device=device)
            m = Meter(device)
            with m.measure():
                frames = pipe(
                    video,
                    prompt="a dog running on a beach",
                    num_inference_steps=2,
                    generator=torch.Generator().manual_seed(0),
                ).frames
            res = dict(peak_mem_gib=m.peak_gib, time_s=m.time_s, frames_shape=list(frames.shape))
        except Exception as e:  # noqa: BLE001 - report and go on to the next mode
            res = dict(error=f"{type(e).__name__}: {e}"[:500])
        results[mode] = res
        log.info("pipeline %s: %s", mode, res)
    pipe.remove_all_hooks()
    return results


def attach_estimates(result: dict, sizes: dict, dry: bool) -> None:
    """Add ``estimated_peak_gib`` (gsdit.dit.memory_estimate, same shapes) beside each measured peak."""
    from gsdit.dit.memory_configs import MODELS, ModelConfigs
    from gsdit.dit.memory_estimate import estimate

    shape = (sizes["frames"], sizes["height"], sizes["width"])
    cfg = (
        ModelConfigs(
            "tiny",
            "",
            sizes["transformer"],
            sizes["vae"],
            sizes["t5"],
            shape,
            max_text_len=sizes["transformer"]["max_text_seq_length"],
        )
        if dry
        else MODELS["2b"]
    )
    est = estimate(cfg, *shape)
    gib = 2**30
    inf = est["inference"]
    result["estimate"] = dict(
        kind=est["kind"] + " (bf16; the dry run measures fp32)" if dry else est["kind"],
        weights_gib={k: round(v / gib, 3) for k, v in inf["weights_bytes"].items()},
        stage_activation_gib={k: round(v / gib, 3) for k, v in inf["stage_activation_bytes"].items()},
        stage_errors=inf["stage_errors"],
    )
    step = inf["stage_activation_bytes"].get("step")
    if "denoise_step" in result and step is not None:
        result["denoise_step"]["estimated_peak_gib"] = round(
            (inf["weights_bytes"]["transformer"] + step) / gib, 3
        )
    if "train_step" in result:
        result["train_step"]["estimated_peak_gib"] = round(est["training"]["peak_bytes"] / gib, 3)
    for mode, row in result.get("pipeline", {}).items():
        if isinstance(row, dict) and mode in inf["modes"]:
            peak = inf["modes"][mode]["peak_bytes"]
            row["estimated_peak_gib"] = None if peak is None else round(peak / gib, 3)
            row["estimate_set_by"] = inf["modes"][mode]["stage"]


def print_comparison(result: dict) -> None:
    """One line per measured row: measured and estimated peak GiB."""
    rows = [("training step", result.get("train_step", {})), ("denoise step", result.get("denoise_step", {}))]
    rows += [(mode, row) for mode, row in result.get("pipeline", {}).items() if isinstance(row, dict)]
    print(f"{'row':45s} {'measured GiB':>12s} {'estimated GiB':>13s}")
    for name, row in rows:
        measured = row.get("peak_mem_gib") or row.get("error") or row.get("skipped") or "-"
        print(f"{name:45s} {str(measured)[:12]:>12s} {str(row.get('estimated_peak_gib', '-')):>13s}")


def main(argv: list[str] | None = None) -> int:
    import diffusers

    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--dry-run", action="store_true", help="CPU, tiny sizes: check the code path only")
    parser.add_argument("--out", type=Path, default=None, help="JSON output (default: results/dit_gpu.json)")
    parser.add_argument("--train-steps", type=int, default=2, help="timed training steps (after one warm-up)")
    parser.add_argument("--skip-pipeline", action="store_true", help="measure the transformer only")
    parser.add_argument(
        "--skip-sequential", action="store_true", help="skip sequential CPU offload (slowest)"
    )
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s: %(message)s")
    dry = args.dry_run
    if not dry and not torch.cuda.is_available():
        print("error: no CUDA device (use --dry-run to check the code path on CPU)", file=sys.stderr)
        return 2
    device = torch.device("cpu" if dry else "cuda")
    sizes = (
        TINY
        if dry
        else dict(transformer=TRANSFORMER_2B, vae=VAE_2B, t5=T5_XXL, frames=49, height=320, width=512)
    )
    tcfg = sizes["transformer"]
    lat = ((sizes["frames"] - 1) // 4 + 1, 16, sizes["height"] // 8, sizes["width"] // 8)
    text_len, text_dim = tcfg["max_text_seq_length"], tcfg["text_embed_dim"]
    tokens = lat[0] * (lat[2] // 2) * (lat[3] // 2)
    t_all = time.perf_counter()
    result: dict = dict(
        dry_run=dry,
        device=torch.cuda.get_device_name() if not dry else platform.processor() or "cpu",
        torch=torch.__version__,
        diffusers=diffusers.__version__,
        video=dict(frames=sizes["frames"], height=sizes["height"], width=sizes["width"]),
        latents=list(lat),
        video_tokens=tokens,
        text_tokens=text_len,
    )

    # 1. Base transformer (bf16) and the exactness of widening at full size
    base = build_transformer(tcfg, device, torch.bfloat16)
    result["transformer_params"] = sum(p.numel() for p in base.parameters())
    result["widen_exact_bf16"] = widen_exactness(base, device, lat, text_len, text_dim)
    log.info("widen exactness: %s", result["widen_exact_bf16"])
    del base
    if device.type == "cuda":
        torch.cuda.empty_cache()

    # 2. Training step (fp32 master weights, bf16 autocast, gradient checkpointing)

    tr = widen_patch_embed(build_transformer(tcfg, device, torch.float32), extra_channels=16)
    result["train_step"] = train_step(tr, device, lat, text_len, text_dim, args.train_steps, dry)
    log.info("train step: %s", result["train_step"])
    if device.type == "cuda":
        torch.cuda.empty_cache()

    # 3. Denoising step (bf16 weights, CFG batch 2)
    result["denoise_step"] = denoise_step(
        tr, device, lat, text_len, text_dim, torch.bfloat16 if not dry else torch.float32
    )
    log.info("denoise step: %s", result["denoise_step"])
    del tr
    if device.type == "cuda":
        torch.cuda.empty_cache()
    result["transformer_weights_resident_gib"] = _allocated_gib(device)

    # 4. Whole pipeline under each memory mode
    if not args.skip_pipeline:
        tr = build_transformer(tcfg, device, torch.bfloat16)
        modes = [
            "none",
            "model_cpu_offload",
            "model_cpu_offload+vae_tiling",
            "model_cpu_offload+vae_tiling+vae_slicing",
        ]
        if not args.skip_sequential:
            modes.append("sequential_cpu_offload")
        result["pipeline"] = pipeline_memory(
            tr, device, sizes, torch.bfloat16 if not dry else torch.float32, dry, modes
        )
    attach_estimates(result, sizes, dry)
    result["total_s"] = round(time.perf_counter() - t_all, 1)
    text = json.dumps(result, indent=2)
    print(text)
    print_comparison(result)
    out = args.out or (None if dry else Path(__file__).resolve().parent / "results" / "dit_gpu.json")
    if out is not None:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(text + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
