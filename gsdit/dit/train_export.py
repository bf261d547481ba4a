"""The end of a GS-DiT training run: RUN/final (the GS-DiT checkpoint), RUN/final_eval.json, RUN/sample.mp4.

:func:`export_final` writes the trained transformer (EMA weights when kept) as a full pipeline or a
transformer-only checkpoint; :func:`final_eval` measures whether the model uses the render (loss with the
cached guidance vs. zeroed guidance at fixed timesteps and noise); :func:`final_sample` generates the first
training clip from its guidance.
"""

from __future__ import annotations

import dataclasses
import json
import logging
from pathlib import Path

import numpy as np
import torch

from gsdit.dit.checkpoint import read_meta, write_meta
from gsdit.dit.config import TrainConfig
from gsdit.dit.data import crop_resize, list_samples
from gsdit.dit.guidance import sample_video_latents
from gsdit.dit.model import add_noise, diffusion_loss, gsdit_forward, pad_front
from gsdit.dit.widen import install_guidance_projection
from gsdit.errors import InputError
from gsdit.io.atomic import atomic_dir
from gsdit.io.video import read_video, write_video

__all__ = [
    "components_source",
    "load_scheduler",
    "export_final",
    "final_eval",
    "pipeline_with",
    "final_sample",
]

logger = logging.getLogger(__name__)


def components_source(base: str) -> str:
    """Where the VAE / T5 / tokenizer / scheduler of a base or GS-DiT checkpoint live."""
    meta = read_meta(base)
    if meta is not None and not (Path(base) / "model_index.json").is_file():
        if meta.base_model is None:
            raise InputError(f"{base}: transformer-only GS-DiT checkpoint without base_model")
        return meta.base_model
    return base


def load_scheduler(source: str):
    import diffusers

    cfg = diffusers.CogVideoXDDIMScheduler.load_config(source, subfolder="scheduler")
    cls = getattr(diffusers, cfg.get("_class_name", "CogVideoXDDIMScheduler"))
    return cls.from_pretrained(source, subfolder="scheduler")


def export_final(cfg: TrainConfig, run: Path, unwrapped, full_state: dict, ema, meta, base: str):
    """Write RUN/final (EMA weights if kept); returns the exported transformer."""
    from diffusers import CogVideoXTransformer3DModel

    export = CogVideoXTransformer3DModel.from_config(unwrapped.config)
    install_guidance_projection(export, meta.base_in_channels)
    export.load_state_dict({k: v.detach().float().cpu() for k, v in full_state.items()}, strict=True)
    if ema is not None:
        ema.copy_to(export.parameters())
    export.eval()
    meta = dataclasses.replace(meta, base_model=components_source(base))
    with atomic_dir(run / "final") as tmp:
        if cfg.export_full_pipeline:
            pipe = pipeline_with(export, base, cfg.guidance_encoding, meta)
            pipe.save_pretrained(tmp)
        else:
            export.save_pretrained(tmp / "transformer")
            write_meta(tmp, meta)
    return export


@torch.no_grad()
def final_eval(
    run: Path, transformer, dataset, scheduler, n_pad: int, rotary_fn, device, n: int = 8, norm=None
) -> dict:
    """Does the model use the render? Loss on up to ``n`` clips at fixed t and noise, with the cached guidance
    and with the guidance latents zeroed (``norm``: the run's :class:`~gsdit.dit.latent_norm.ChannelNorm`,
    applied to both as in training); written to RUN/final_eval.json."""
    tr = transformer.to(device).eval()
    scaling = float(dataset.manifest["scaling_factor"])
    steps = torch.tensor([100, 300, 500, 700, 900])
    a_t = scheduler.alphas_cumprod.to(torch.float32)[steps].to(device)
    pred_type = scheduler.config.prediction_type
    losses = {"guidance": [], "zero_guidance": []}
    for i in range(min(n, len(dataset))):
        item = dataset[i]
        x0 = sample_video_latents(item["posterior"][None].float(), scaling, sample=False)
        g = item["guidance"][None].float()
        if norm is not None:
            x0, g = norm.apply(x0, dim=2), norm.apply(g, dim=2)
        x0 = pad_front(x0, n_pad).expand(len(steps), *x0.shape[1:]).to(device)
        g = pad_front(g, n_pad).expand(len(steps), *x0.shape[1:]).to(device)
        text = item["prompt_embeds"][None].float().expand(len(steps), -1, -1).to(device)
        noise = torch.randn(x0.shape, generator=torch.Generator().manual_seed(i)).to(device)
        z_t = add_noise(x0, noise, a_t)
        rot = rotary_fn(tr.config, x0.shape[1], x0.shape[3], x0.shape[4], device=device)
        for key, guide in (("guidance", g), ("zero_guidance", torch.zeros_like(g))):
            pred = gsdit_forward(tr, z_t, guide, text, steps.to(device), rot)
            losses[key].append(diffusion_loss(pred, x0, noise, z_t, a_t, pred_type).mean().item())
    result = {k: float(np.mean(v)) for k, v in losses.items()}
    result.update(timesteps=steps.tolist(), clips=len(losses["guidance"]))
    (run / "final_eval.json").write_text(json.dumps(result, indent=2) + "\n")
    logger.info("final eval loss: %s", result)
    return result


def pipeline_with(transformer, base: str, guidance_encoding: str, meta=None):
    """A GSDiTPipeline of ``transformer`` and the base's other components; ``meta``: its gsdit.json record
    (the latent norm travels in it)."""
    from diffusers import AutoencoderKLCogVideoX
    from transformers import AutoTokenizer, T5EncoderModel

    from gsdit.dit.pipeline import GSDiTPipeline  # imports diffusers (seconds): only when exporting

    src = components_source(base)
    pipe = GSDiTPipeline(
        vae=AutoencoderKLCogVideoX.from_pretrained(src, subfolder="vae"),
        text_encoder=T5EncoderModel.from_pretrained(src, subfolder="text_encoder"),
        tokenizer=AutoTokenizer.from_pretrained(src, subfolder="tokenizer"),
        transformer=transformer,
        scheduler=load_scheduler(src),
        guidance_encoding=guidance_encoding,
    )
    if meta is not None:
        pipe.gsdit_meta = dataclasses.replace(meta, guidance_encoding=guidance_encoding)
    return pipe


def final_sample(cfg: TrainConfig, run: Path, transformer, base: str, meta=None) -> None:
    """[guidance | generated | original] of the first training clip, when its pixels are at hand."""
    pairs = Path(cfg.data_dir) if cfg.data_dir else run / "data"
    if cfg.guidance_source != "render" or not pairs.is_dir():
        logger.info("no pixel guidance at hand: skipping the final sample")
        return
    sample = list_samples(pairs)[0]
    guide, fps = read_video(sample / "guidance.mp4", max_frames=cfg.num_frames)
    video, _ = read_video(sample / "video.mp4", max_frames=cfg.num_frames)
    guide, video = crop_resize(guide, cfg.height, cfg.width), crop_resize(video, cfg.height, cfg.width)
    pipe = pipeline_with(transformer, base, cfg.guidance_encoding, meta)
    pipe.set_progress_bar_config(disable=True)
    if torch.cuda.is_available():
        pipe.enable_model_cpu_offload()
    caption = (sample / "caption.txt").read_text().strip()
    out = pipe(
        guide,
        prompt=caption,
        num_inference_steps=cfg.sample_steps,
        generator=torch.Generator().manual_seed(cfg.seed),
    ).frames[0]
    gen = (np.clip(out, 0, 1) * 255).round().astype(np.uint8)
    write_video(run / "sample.mp4", np.concatenate([guide, gen, video], axis=2), fps=fps)
