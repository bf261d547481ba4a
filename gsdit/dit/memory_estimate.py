"""Expected peak GPU memory of GS-DiT inference (per offload mode) and of a training step — estimates.

Nothing here runs on a GPU. Two ingredients: the weight bytes of each component (:mod:`gsdit.dit.memory`:
exact parameter counts × bytes per dtype) and the activation bytes of each stage, traced on the meta device
(:mod:`gsdit.dit.memory_trace`: the real diffusers / transformers / gsdit code runs at full size on
shape-only tensors and the bytes of the tensors it creates are summed while they live; attention is
allocated like a flash kernel, as CUDA runs it). ``benchmarks/dit_gpu.py`` measures the same quantities on
a GPU and prints these estimates beside them.

Inference stages (bf16, one video, classifier-free guidance: the transformer sees a batch of 2):

* ``A_text``   one T5 call on ``max_text_len`` tokens (the pipeline makes two: prompt, negative prompt);
* ``A_enc``    VAE encoding of the T = (F−1)/4 + 1 guidance frames, one 1-frame clip each, as one batch;
* ``A_step``   one denoiser call (position embeddings, widened patch embed, all blocks, CFG combination);
* ``A_dec``    VAE decoding of the T latent frames (diffusers decodes 2 latent frames at a time with a
  causal conv cache; with tiling, in overlapping spatial tiles; ``A_enc_tiled`` likewise);
* ``C``        tensors carried across stages (text embeddings, guidance and noise latents), added to all.

With W_t5, W_tr, W_vae the bf16 weight bytes, the peaks are

* none:                 W_t5 + W_tr + W_vae + max(A_text, A_enc, A_step, A_dec) + C
* model CPU offload:    max(W_t5 + A_text, W_t5 + W_vae + A_enc, W_tr + W_vae + A_step, W_vae + A_dec) + C
  (diffusers' hooks offload a model only when the next one in ``text_encoder->transformer->vae`` starts, so
  T5 is still resident while the VAE encodes the guidance, and the VAE stays resident from encoding on);
* + VAE tiling:         the same with A_enc_tiled, A_dec_tiled;
* sequential offload:   W_module + B + max(A_text, A_enc, A_step, A_dec) + C, with W_module the largest set
  of parameters one module owns (moved in just for its forward) and B the floating buffers, which
  diffusers leaves resident.

Training step (``train_dit`` / ``dit_gpu.py``: fp32 master weights, bf16 autocast, gradient checkpointing,
AdamW, batch 1; P the widened transformer's parameters, 4 bytes each):

* forward:   4P (weights) + 8P (AdamW m, v) + 2P (autocast's bf16 copies, cached until autocast exits)
  + A_fwd (traced: activations, the checkpointed block inputs)
* backward:  4P + 8P + 2·P_block (bf16 copies of the recomputed block) + A_bwd (traced: recomputation,
  gradients flowing, and the fp32 parameter gradients as they accumulate, 4P at the end)
* optimiser: 4P + 4P (gradients) + A_opt (traced ``AdamW(foreach=True).step()``: m, v and the foreach
  temporaries, √v for all parameters at once)

Not counted anywhere: the CUDA context, cuDNN / cuBLAS workspaces, the caching allocator's rounding and
fragmentation, host-side copies. Expect measured ``max_memory_allocated`` a few percent above these numbers
and ``nvidia-smi`` higher still (reserved memory, context).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import torch

from gsdit.dit.checks import check_frames, check_size
from gsdit.dit.memory import (
    GUIDANCE_CHANNELS,
    component_counts,
    meta_text_encoder,
    meta_transformer,
    meta_vae,
    model_configs,
)
from gsdit.dit.memory_configs import ModelConfigs
from gsdit.dit.memory_trace import LiveBytes, fused_attention

__all__ = [
    "Workload",
    "INFERENCE_MODES",
    "trace_inference",
    "inference_peaks",
    "trace_training",
    "training_peak",
    "estimate",
]

log = logging.getLogger(__name__)
BF16 = torch.bfloat16
INFERENCE_MODES = (
    "none",
    "model_cpu_offload",
    "model_cpu_offload+vae_tiling",
    "model_cpu_offload+vae_tiling+vae_slicing",
    "sequential_cpu_offload",
)


@dataclass(frozen=True)
class Workload:
    """One generation / training sample: F frames of H × W pixels (F = 8k+1; H, W multiples of 16)."""

    frames: int
    height: int
    width: int
    cfg: bool = True  # classifier-free guidance at inference: transformer batch 2

    def __post_init__(self) -> None:
        check_frames(self.frames, "frames")
        check_size(self.height, self.width, "size")

    def latent(self, vae_cfg: dict) -> tuple[int, int, int]:
        """(T, h, w) latent frames and size."""
        spatial = 2 ** (len(vae_cfg["block_out_channels"]) - 1)
        temporal = int(vae_cfg.get("temporal_compression_ratio", 4))
        return (self.frames - 1) // temporal + 1, self.height // spatial, self.width // spatial


def _bf16(model: torch.nn.Module) -> torch.nn.Module:
    """The model cast to bf16 (``nn.Module.to`` itself: diffusers' override warns about fp32 modules)."""
    return torch.nn.Module.to(model, dtype=BF16)


def _meta(*shape, dtype=BF16) -> torch.Tensor:
    return torch.empty(*shape, device="meta", dtype=dtype)


def _nbytes(*tensors: torch.Tensor) -> int:
    return sum(t.numel() * t.element_size() for t in tensors)


def _traced(fn, preload: int = 0) -> int:
    """Peak bytes of the tensors ``fn()`` creates (plus ``preload`` bytes alive from the start)."""
    with LiveBytes() as m:
        m.add(preload)
        fn()
    return m.peak


def trace_inference(cfg: ModelConfigs, work: Workload) -> tuple[dict[str, int], dict[str, str]]:
    """Activation bytes of each inference stage (module docstring), traced on the meta device in bf16.

    Returns (stages, errors): a stage whose code raises on these shapes (so would raise on a GPU too) is
    left out of ``stages`` and its one-line error is in ``errors``.
    """
    from gsdit.dit.guidance import encode_guidance, guidance_frame_indices
    from gsdit.dit.model import gsdit_forward, rotary_embeddings, temporal_padding

    t_lat, h, w = work.latent(cfg.vae)
    n_cfg = 2 if work.cfg else 1
    stages: dict[str, int] = {}
    errors: dict[str, str] = {}

    def run(name: str, fn, preload: int = 0) -> None:
        try:
            stages[name] = _traced(fn, preload)
        except RuntimeError as e:
            errors[name] = f"{type(e).__name__}: {str(e).splitlines()[0]}"
            log.warning("%s: stage %s fails on these shapes: %s", cfg.name, name, errors[name])

    with torch.no_grad(), fused_attention():
        te = _bf16(meta_text_encoder(cfg.text_encoder))
        ids = torch.zeros(1, cfg.max_text_len, dtype=torch.long, device="meta")
        run("text", lambda: te(ids)[0].to(BF16))

        vae = _bf16(meta_vae(cfg.vae)).eval()
        frames = _meta(1, len(guidance_frame_indices(work.frames, 4)), 3, work.height, work.width)
        z_vae = _meta(1, cfg.vae["latent_channels"], t_lat, h, w)
        variants = (("", False, False), ("_tiled", True, False), ("_tiled_sliced", True, True))
        for suffix, tiling, slicing in variants:
            if tiling:
                vae.enable_tiling()
            else:
                vae.disable_tiling()
            if slicing:
                vae.enable_slicing()
            else:
                vae.disable_slicing()
            # the pipeline copies the guidance frames to the GPU: they are alive while encoding
            run("encode" + suffix, lambda: encode_guidance(vae, frames), preload=_nbytes(frames))
            if not slicing:  # slicing splits batches: decoding one video is unchanged
                run("decode" + suffix, lambda: vae.decode(z_vae).sample)

        tr = _bf16(meta_transformer(cfg.transformer, GUIDANCE_CHANNELS)).eval()
        n_pad = temporal_padding(tr.config, t_lat)
        c = cfg.transformer["out_channels"]
        z = _meta(n_cfg, n_pad + t_lat, c, h, w)
        g = _meta(n_cfg, n_pad + t_lat, GUIDANCE_CHANNELS, h, w)
        text = _meta(n_cfg, cfg.max_text_len, cfg.transformer["text_embed_dim"])
        t = torch.zeros(n_cfg, dtype=torch.long, device="meta")

        def step() -> None:
            rotary = rotary_embeddings(tr.config, n_pad + t_lat, h, w, device="meta")
            pred = gsdit_forward(tr, z, g, text, t, rotary).float()
            if work.cfg:
                uncond, cond = pred.chunk(2)
                pred = uncond + 6.0 * (cond - uncond)

        run("step", step)
        # carried between stages: text embeddings, guidance latents (plain and CFG-batched), the fp32 noise
        # latents and their bf16 CFG batch
        latents = _nbytes(_meta(1, n_pad + t_lat, c, h, w, dtype=torch.float32))
        stages["carried"] = _nbytes(text) + _nbytes(g) + _nbytes(g) // n_cfg + latents + _nbytes(z)
    return stages, errors


def inference_peaks(
    weights: dict[str, int], buffers: int, largest_module: int, a: dict[str, int], errors: dict[str, str]
) -> dict:
    """Peak bytes of each mode of :data:`INFERENCE_MODES` from weight bytes and stage activations.

    ``weights``: bf16 bytes of ``text_encoder``, ``transformer`` (the widened one), ``vae``; ``buffers``:
    bf16 bytes of all floating buffers; ``largest_module``: bf16 bytes of the largest module's own
    parameters; ``a`` and ``errors``: :func:`trace_inference`'s. Returns {mode: {"peak_bytes", "stage"}}
    (stage: the term that sets the peak), or {mode: {"peak_bytes": None, "error"}} where a stage the mode
    runs fails.
    """
    w_t5, w_tr, w_vae = weights["text_encoder"], weights["transformer"], weights["vae"]

    def peak(terms: list[tuple[str, int]]) -> dict:  # [(stage, weight bytes resident during it)]
        failed = [k for k, _ in terms if k in errors]
        if failed:
            return {"peak_bytes": None, "stage": failed[0], "error": errors[failed[0]]}
        total = {k: resident + a[k] for k, resident in terms}
        stage = max(total, key=total.get)
        return {"peak_bytes": total[stage] + a["carried"], "stage": stage}

    def offload(enc: str, dec: str) -> dict:
        return peak([("text", w_t5), (enc, w_t5 + w_vae), ("step", w_tr + w_vae), (dec, w_vae)])

    stages = ("text", "encode", "step", "decode")
    return {
        "none": peak([(k, w_t5 + w_tr + w_vae) for k in stages]),
        "model_cpu_offload": offload("encode", "decode"),
        "model_cpu_offload+vae_tiling": offload("encode_tiled", "decode_tiled"),
        "model_cpu_offload+vae_tiling+vae_slicing": offload("encode_tiled_sliced", "decode_tiled"),
        "sequential_cpu_offload": peak([(k, largest_module + buffers) for k in stages]),
    }


def _checkpoint(fn, *args):
    return torch.utils.checkpoint.checkpoint(fn, *args, use_reentrant=False, preserve_rng_state=False)


def trace_training(cfg: ModelConfigs, work: Workload, batch: int = 1) -> dict[str, int]:
    """Traced terms of a training step (module docstring): ``fwd``, ``bwd``, ``opt`` bytes; ``block``
    params of one transformer block. The transformer runs in bf16 on the meta device with diffusers'
    gradient checkpointing; each parameter gradient is accounted in fp32 as it accumulates."""
    from gsdit.dit.model import diffusion_loss, gsdit_forward, rotary_embeddings, temporal_padding

    t_lat, h, w = work.latent(cfg.vae)
    tr = _bf16(meta_transformer(cfg.transformer, GUIDANCE_CHANNELS)).train()
    tr.enable_gradient_checkpointing(_checkpoint)
    n_pad = temporal_padding(tr.config, t_lat)
    c = cfg.transformer["out_channels"]
    shape = (batch, n_pad + t_lat, c, h, w)
    x0, noise, zt = (_meta(*shape, dtype=torch.float32) for _ in range(3))
    g = _meta(batch, n_pad + t_lat, GUIDANCE_CHANNELS, h, w)
    text = _meta(batch, cfg.max_text_len, cfg.transformer["text_embed_dim"])
    t = torch.zeros(batch, dtype=torch.long, device="meta")
    a_t = _meta(batch, dtype=torch.float32)
    tracker = LiveBytes()

    def fp32_grad(p: torch.Tensor) -> None:  # the fp32 master gradient it stands for; drop the bf16 one
        tracker.add(4 * p.numel())
        p.grad = None

    handles = [p.register_post_accumulate_grad_hook(fp32_grad) for p in tr.parameters()]
    with fused_attention(), tracker:
        rotary = rotary_embeddings(tr.config, n_pad + t_lat, h, w, device="meta")
        pred = gsdit_forward(tr, zt.to(BF16), g, text, t, rotary)
        loss = diffusion_loss(pred, x0, noise, zt, a_t, "v_prediction").mean()
        del pred
        fwd = tracker.peak
        tracker.reset_peak()
        loss.backward()
        bwd = tracker.peak
    for hd in handles:
        hd.remove()
    block = sum(p.numel() for p in tr.transformer_blocks[0].parameters())
    del tr, loss, rotary

    master = meta_transformer(cfg.transformer, GUIDANCE_CHANNELS)  # fp32 master weights
    params = list(master.parameters())
    for p in params:
        p.grad = torch.empty_like(p)
    opt = torch.optim.AdamW(params, lr=3e-5, betas=(0.9, 0.95), weight_decay=1e-4, foreach=True)
    with LiveBytes() as m:  # clip_grad_norm_ adds one scalar per parameter: left out (foreach refuses meta)
        opt.step()
    return {"fwd": fwd, "bwd": bwd, "opt": m.peak, "block_params": block}


def training_peak(params: int, tr: dict[str, int]) -> dict:
    """Peak bytes of a training step's phases from the widened transformer's ``params`` and the traces."""
    phases = {
        "forward": 4 * params + 8 * params + 2 * params + tr["fwd"],
        "backward": 4 * params + 8 * params + 2 * tr["block_params"] + tr["bwd"],
        "optimizer": 4 * params + 4 * params + tr["opt"],
    }
    phase = max(phases, key=phases.get)
    return {"peak_bytes": phases[phase], "phase": phase, "phases": phases}


def estimate(
    model: str | ModelConfigs,
    frames: int | None = None,
    height: int | None = None,
    width: int | None = None,
    training: bool = True,
) -> dict:
    """Counts and peak-memory estimates of one base at one video size (default: its native size).

    Returns a JSON-able dict: ``components`` (counts and bytes per dtype), ``inference`` (bf16 weights,
    traced stage activations, each mode's peak), ``training`` (the step's phases and peak), all in bytes.
    """
    cfg = model_configs(model)
    f0, h0, w0 = cfg.native
    work = Workload(frames or f0, height or h0, width or w0)
    counts = component_counts(cfg)
    t_lat, h, w = work.latent(cfg.vae)
    sizes = (work.frames, work.height, work.width)
    p_t = cfg.transformer.get("patch_size_t") or 1
    p = cfg.transformer["patch_size"]
    tokens = -(-t_lat // p_t) * (h // p) * (w // p)
    log.info("%s: tracing inference, %d x %dx%d, %d video tokens", cfg.name, *sizes, tokens)
    stages, errors = trace_inference(cfg, work)
    names = ("text_encoder", "transformer_gsdit", "vae")
    weights = {n.removesuffix("_gsdit"): counts[n].weight_bytes("bf16") for n in names}
    buffers = sum(2 * counts[n].buffer_elems for n in names)
    largest = 2 * max(counts[n].largest_module_params for n in names)
    report = {
        "model": cfg.name,
        "hub_id": cfg.hub_id,
        "kind": "estimate: parameter counts of meta-device models; activations traced on the meta device",
        "workload": {
            "frames": work.frames,
            "height": work.height,
            "width": work.width,
            "latent_frames": t_lat,
            "latent_size": [h, w],
            "video_tokens": tokens,
            "text_tokens": cfg.max_text_len,
            "cfg_batch": 2 if work.cfg else 1,
        },
        "components": {k: v.to_dict() for k, v in counts.items()},
        "inference": {
            "dtype": "bf16",
            "weights_bytes": weights,
            "buffers_bytes": buffers,
            "largest_module_bytes": largest,
            "stage_activation_bytes": stages,
            "stage_errors": errors,
            "modes": inference_peaks(weights, buffers, largest, stages, errors),
        },
    }
    if training:
        log.info("%s: tracing a training step", cfg.name)
        tr = trace_training(cfg, work)
        report["training"] = {
            "batch": 1,
            "trainable_params": counts["transformer_gsdit"].params,
            "traced_bytes": tr,
            **training_peak(counts["transformer_gsdit"].params, tr),
        }
    return report
