"""Inference entry point: rendered guidance videos in, GS-DiT videos out (for the ``gsdit generate`` CLI).

``load_pipeline`` picks device, dtype and memory options; ``generate_from_guidance`` runs the pipeline on
each guidance video in turn and returns uint8 frames (``generate_videos`` also returns each video's window
plan): a video of any length, in overlapping windows when it is longer than one (:mod:`gsdit.dit.long`).
Both check their options first (:mod:`gsdit.dit.checks`): a CUDA device that is not there, a checkpoint
path that does not exist or a hub id while offline fail in one line before anything is loaded;
``check_generate_options`` does all of it for a caller that has work to do before loading (``gsdit
generate`` renders first).
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
import torch

from gsdit.dit.checkpoint import dtype_kwargs
from gsdit.dit.checks import check_device, check_generate_options, check_sampling, resolve_dit_source
from gsdit.errors import InputError
from gsdit.utils.cpu import cpu_bf16_fast

__all__ = [
    "OFFLOAD_MODES",
    "load_pipeline",
    "effective_guidance_scale",
    "generate_from_guidance",
    "generate_videos",
    "check_generate_options",
]

logger = logging.getLogger(__name__)

OFFLOAD_MODES = ("none", "model", "sequential")


def load_pipeline(
    dit_path: str | Path,
    device: str | torch.device | None = None,
    dtype: torch.dtype | str | None = None,
    offload: str = "none",
    vae_tiling: bool = False,
    vae_slicing: bool = False,
    base_model: str | None = None,
):
    """A ready :class:`~gsdit.dit.pipeline.GSDiTPipeline` from a GS-DiT checkpoint or a CogVideoX base.

    device: None → CUDA if available, else CPU. dtype: None → bfloat16 on CUDA, float32 on CPU.
    offload: "none" (all on ``device``), "model" (model CPU offload) or "sequential" (sequential CPU
    offload); the offload modes need CUDA.
    """
    from gsdit.dit.pipeline import GSDiTPipeline  # imports diffusers (seconds): only when loading

    if offload not in OFFLOAD_MODES:
        raise InputError(f"offload must be one of {OFFLOAD_MODES}, got {offload!r}")
    device = check_device(device)
    if isinstance(dtype, str):
        try:
            dtype = {"float32": torch.float32, "bfloat16": torch.bfloat16, "float16": torch.float16}[dtype]
        except KeyError:
            raise InputError(f"dtype must be float32, bfloat16 or float16, got {dtype!r}") from None
    dtype = dtype or (torch.bfloat16 if device.type == "cuda" else torch.float32)
    if device.type == "cpu" and dtype == torch.bfloat16 and not cpu_bf16_fast():
        logger.warning(
            "bfloat16 on this CPU is emulated (no AVX-512 BF16 or AMX): expect it to be many times slower "
            "than float32; leave --dtype out for float32"
        )
    if offload != "none" and device.type != "cuda":
        raise InputError(f"offload={offload!r} needs a CUDA device, got {device}")
    source = resolve_dit_source(dit_path, "dit checkpoint")
    try:
        pipe = GSDiTPipeline.from_pretrained(source, base_model=base_model, **dtype_kwargs(dtype))
    except (OSError, ValueError) as e:
        raise InputError(f"cannot load a GS-DiT / CogVideoX pipeline from {dit_path}: {e}") from None
    if offload == "model":
        pipe.enable_model_cpu_offload(device=device)
    elif offload == "sequential":
        pipe.enable_sequential_cpu_offload(device=device)
    else:
        pipe.to(device)
    if vae_tiling:
        pipe.enable_vae_tiling()
    if vae_slicing:
        pipe.enable_vae_slicing()
    return pipe


def generate_from_guidance(
    guidance_videos: list[np.ndarray],  # each [F, H, W, 3] uint8, any F >= 1, H, W multiples of 16
    dit_path: str | Path,
    *args,
    **kwargs,
) -> list[np.ndarray]:  # each [F, H, W, 3] uint8
    """Generate one video per guidance video: the frames of :func:`generate_videos` (same arguments)."""
    return [v.frames for v in generate_videos(guidance_videos, dit_path, *args, **kwargs)]


def effective_guidance_scale(prompt: str | None, negative_prompt: str | None, guidance_scale: float) -> float:
    """1.0 when classifier-free guidance cannot change the result, else ``guidance_scale``.

    GS-DiT conditions both CFG branches on the render; they differ only in the text. With the prompt equal to
    the negative prompt (both empty by default, as in ``gsdit generate`` without ``--prompt``) the two noise
    predictions are the same, ``uncond + s · (cond − uncond) = cond``, so the second transformer pass per
    step is skipped: the same video in half the time.
    """
    if guidance_scale > 1.0 and (prompt or "") == (negative_prompt or ""):
        return 1.0
    return guidance_scale


def generate_videos(
    guidance_videos: list[np.ndarray],  # each [F, H, W, 3] uint8, any F >= 1, H, W multiples of 16
    dit_path: str | Path,
    prompt: str | list[str] | None = None,
    num_inference_steps: int = 50,
    guidance_scale: float = 6.0,
    seed: int = 0,
    offload: str = "none",
    device: str | torch.device | None = None,
    dtype: torch.dtype | str | None = None,
    vae_tiling: bool = False,
    vae_slicing: bool = False,
    negative_prompt: str | None = None,
    progress: bool = False,
    pipe=None,
    window: int | None = None,
    overlap: int | None = None,
    long_mode: str = "condition",
):  # list[gsdit.dit.long.LongVideo]
    """Generate one video per guidance video (render of the pseudo 4D Gaussian field at every frame).

    ``prompt`` is one prompt for all videos or one per video (None: empty prompt). Video i uses the
    generator seeded ``seed + i``. ``pipe``: an already loaded pipeline (then ``dit_path`` and the loading
    options are ignored). ``window`` (8k+1 frames, default the model's native count), ``overlap`` (4m+1)
    and ``long_mode`` (``condition`` / ``blend``) say how a video longer than one window is generated
    (:func:`gsdit.dit.long.generate_video`); one that fits a window is generated as one window.
    """
    from gsdit.dit.long import check_long_options, generate_video

    check_sampling(num_inference_steps, guidance_scale, ("num_inference_steps", "guidance_scale"))
    check_long_options(window, overlap, long_mode)
    if not isinstance(guidance_videos, list | tuple) or not guidance_videos:
        raise InputError("guidance_videos must be a non-empty list of [F, H, W, 3] uint8 arrays")
    for i, v in enumerate(guidance_videos):
        if not isinstance(v, np.ndarray) or v.ndim != 4 or v.shape[-1] != 3 or v.dtype != np.uint8:
            shape = getattr(v, "shape", None)
            raise InputError(
                f"guidance video {i}: expected [F, H, W, 3] uint8, got {shape} {getattr(v, 'dtype', '')}"
            )
    prompts = prompt if isinstance(prompt, list | tuple) else [prompt] * len(guidance_videos)
    if len(prompts) != len(guidance_videos):
        raise InputError(f"prompt: {len(prompts)} prompts for {len(guidance_videos)} guidance videos")
    if pipe is None:
        pipe = load_pipeline(dit_path, device, dtype, offload, vae_tiling, vae_slicing)
    pipe.set_progress_bar_config(disable=not progress)
    outs = []
    for i, (video, text) in enumerate(zip(guidance_videos, prompts, strict=True)):
        scale = effective_guidance_scale(text, negative_prompt, guidance_scale)
        if scale != guidance_scale:
            logger.info("video %d: CFG skipped (prompt = negative prompt: both branches are the same)", i)
        try:
            out = generate_video(
                pipe,
                video,
                seed=seed + i,
                window=window,
                overlap=overlap,
                mode=long_mode,
                prompt=text,
                negative_prompt=negative_prompt,
                num_inference_steps=num_inference_steps,
                guidance_scale=scale,
            )
        except ValueError as e:
            raise InputError(f"guidance video {i}: {e}") from None
        outs.append(out)
        logger.info(
            "generated video %d/%d (%d frames, %d windows)",
            i + 1,
            len(guidance_videos),
            len(out.frames),
            len(out.plan.starts),
        )
    return outs
