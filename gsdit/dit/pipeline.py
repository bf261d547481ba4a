"""``GSDiTPipeline``: render of a pseudo 4D Gaussian field in, clean video out (GS-DiT §3.3).

A diffusers ``DiffusionPipeline`` over CogVideoX's components with the widened transformer. One call runs
``check_inputs → encode prompt → encode guidance → prepare latents → denoise → decode``.

Known prefix (long videos, :mod:`gsdit.dit.long`). ``prefix_latents`` [B, P, C, h, w] are clean latents of
the first P latent frames (frames 0 … 4(P−1) of the window). Before every denoiser call at timestep t the
first P latent frames are set to √ᾱ_t · prefix + √(1−ᾱ_t) · ε, with ε the initial noise z_T of those frames
(one noise per frame for the whole run, so the known frames follow a consistent forward trajectory; at
t = T with zero-terminal SNR that is z_T itself), and after the last step to the prefix itself — latent
inpainting (RePaint / SDEdit style) of a known start. Without a prefix the call is unchanged.

Classifier-free guidance. The guidance latents are a structural condition, not something to extrapolate
away from, so both branches of CFG receive them: the unconditional branch is D([z_t, g], c_∅, t) and the
conditional one D([z_t, g], c_text, t); ε̂ = ε̂_∅ + w·(ε̂_text − ε̂_∅) therefore only amplifies the text
condition, while the render steers both (as CogVideoX-Fun treats its control video).

Memory options (methods of diffusers' ``DiffusionPipeline`` plus the VAE ones defined here), with the peak
GPU memory *estimated* by ``gsdit dit memory`` for the 2B GS-DiT at 49×320×512 in bf16 (parameter counts ×
bytes, activations traced on the meta device; ``benchmarks/dit_gpu.py`` measures them on a GPU, none was
lent when this was written):

=============================== ==================================================== ====================
option                          what it does                                         estimated peak
=============================== ==================================================== ====================
none (``pipe.to("cuda")``)      all weights resident: T5-XXL 4.76B (8.9 GiB),        23.1 GiB
                                transformer 1.69B (3.2 GiB), VAE 0.22B (0.4 GiB)
``enable_model_cpu_offload()``  each model moved to the GPU only while it runs; T5   19.9 GiB
                                is still resident while the VAE encodes the
                                guidance, and the VAE stays from then on
``enable_sequential_cpu_offload`` submodule by submodule; slowest                    10.9 GiB
``enable_vae_tiling()``         VAE works on overlapping spatial tiles               with model offload:
                                                                                     14.9 GiB
``enable_vae_slicing()``        VAE encodes / decodes one clip of a batch at a time; + tiling + model
                                the guidance frames are a batch of T one-frame clips offload: 9.7 GiB
=============================== ==================================================== ====================

At every size the encoding of the guidance frames (all T = 13 clips in one batch) sets the peak unless the
VAE slices; at 480×720 it even fails without tiling or slicing (diffusers' ``CogVideoXSafeConv3d`` splits the
3-frame padded input into pieces shorter than its kernel). See ``gsdit/dit/README.md``.
"""

from __future__ import annotations

import inspect
import logging
import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from diffusers import (
    AutoencoderKLCogVideoX,
    CogVideoXDPMScheduler,
    CogVideoXTransformer3DModel,
    DiffusionPipeline,
)
from diffusers.utils import BaseOutput
from diffusers.utils.torch_utils import randn_tensor
from diffusers.video_processor import VideoProcessor

from gsdit.dit.checkpoint import GSDiTMeta, load_gsdit_transformer, read_meta, write_meta
from gsdit.dit.guidance import GUIDANCE_ENCODINGS, encode_guidance, frames_to_tensor, guidance_frame_indices
from gsdit.dit.latent_norm import ChannelNorm, channel_norm_of
from gsdit.dit.model import add_noise, gsdit_forward, pad_front, rotary_embeddings, temporal_padding
from gsdit.dit.widen import guidance_channels, install_guidance_projection

__all__ = ["GSDiTPipeline", "GSDiTPipelineOutput"]

logger = logging.getLogger(__name__)


@dataclass
class GSDiTPipelineOutput(BaseOutput):
    """Output of :class:`GSDiTPipeline`.

    frames: ``np.ndarray`` [B, F, H, W, 3] float in [0, 1] (``output_type="np"``), ``torch.Tensor``
    [B, F, 3, H, W] (``"pt"``), a list of lists of PIL images (``"pil"``) or the latents [B, T, C, h, w]
    (``"latent"``).
    """

    frames: np.ndarray | torch.Tensor | list


class GSDiTPipeline(DiffusionPipeline):
    """GS-DiT: CogVideoX conditioned on the rendered guidance video through a widened patch embedding.

    ``transformer`` must take ``vae.config.latent_channels`` guidance channels after its latent channels:
    a model from :func:`gsdit.dit.widen_patch_embed` or a saved GS-DiT transformer (loaded by diffusers,
    its plain projection is swapped for the exact split one, sharing the weights). ``guidance_encoding``
    says how guidance frames are encoded (see :mod:`gsdit.dit.guidance`); it must match training.
    """

    model_cpu_offload_seq = "text_encoder->transformer->vae"
    _optional_components: list[str] = []

    def __init__(
        self,
        vae: AutoencoderKLCogVideoX,
        text_encoder,
        tokenizer,
        transformer: CogVideoXTransformer3DModel,
        scheduler,
        guidance_encoding: str = "single",
    ):
        super().__init__()
        if guidance_encoding not in GUIDANCE_ENCODINGS:
            raise ValueError(
                f"guidance_encoding must be one of {GUIDANCE_ENCODINGS}, got {guidance_encoding!r}"
            )
        latent_c = vae.config.latent_channels
        if transformer.config.in_channels != 2 * latent_c:
            raise ValueError(
                f"transformer takes {transformer.config.in_channels} input channels, GS-DiT needs "
                f"{2 * latent_c} (latents + guidance): widen a text-to-video CogVideoX base with "
                f"widen_patch_embed(transformer, {latent_c})"
            )
        if not guidance_channels(transformer):  # loaded by plain diffusers: use the exact split projection
            install_guidance_projection(transformer, latent_c)
        if guidance_channels(transformer) != latent_c or transformer.config.out_channels != latent_c:
            raise ValueError(
                f"transformer guidance channels {guidance_channels(transformer)} / out_channels "
                f"{transformer.config.out_channels} do not match the VAE's {latent_c} latent channels"
            )
        self.register_modules(
            vae=vae,
            text_encoder=text_encoder,
            tokenizer=tokenizer,
            transformer=transformer,
            scheduler=scheduler,
        )
        self.vae_scale_factor_spatial = 2 ** (len(vae.config.block_out_channels) - 1)
        self.vae_scale_factor_temporal = int(vae.config.temporal_compression_ratio)
        self.video_processor = VideoProcessor(vae_scale_factor=self.vae_scale_factor_spatial)
        self.gsdit_meta = GSDiTMeta(
            base_in_channels=transformer.config.in_channels - latent_c,
            guidance_channels=latent_c,
            guidance_encoding=guidance_encoding,
            guidance_stride=self.vae_scale_factor_temporal,
        )

    # ------------------------------------------------------------------ loading / saving
    @classmethod
    def from_pretrained(
        cls, pretrained_model_name_or_path: str | os.PathLike, base_model: str | None = None, **kwargs
    ) -> GSDiTPipeline:
        """Load a GS-DiT checkpoint, or a CogVideoX base (local directory or hub id) and widen it.

        * ``DIR`` with ``gsdit.json`` and ``model_index.json``: a full GS-DiT pipeline;
        * ``DIR`` with ``gsdit.json`` only: a transformer-only GS-DiT checkpoint, the other components from
          ``base_model`` (default: the one recorded in ``gsdit.json``);
        * anything else: a CogVideoX pipeline (e.g. ``THUDM/CogVideoX-2b``) whose transformer is widened by
          the VAE's latent channels with zero weights (so it computes exactly the base model at first).

        Other keyword arguments (``dtype`` / ``torch_dtype``, …) go to ``DiffusionPipeline.from_pretrained``.
        """
        path = Path(pretrained_model_name_or_path)
        meta = read_meta(path)
        dtype = kwargs.get("dtype", kwargs.get("torch_dtype"))
        if meta is not None:
            transformer, meta = load_gsdit_transformer(path, dtype=dtype)
            source = path if (path / "model_index.json").is_file() else (base_model or meta.base_model)
            if source is None:
                raise ValueError(
                    f"{path}: transformer-only GS-DiT checkpoint needs base_model= for the VAE and T5"
                )
            kwargs.setdefault("guidance_encoding", meta.guidance_encoding)
        else:
            transformer, meta = load_gsdit_transformer(pretrained_model_name_or_path, dtype=dtype)
            source = pretrained_model_name_or_path
        pipe = super().from_pretrained(source, transformer=transformer, **kwargs)
        meta.guidance_encoding = pipe.gsdit_meta.guidance_encoding
        pipe.gsdit_meta = meta
        return pipe

    def save_pretrained(self, save_directory: str | os.PathLike, **kwargs) -> None:
        """Save as a GS-DiT checkpoint: diffusers' pipeline layout plus ``gsdit.json``."""
        super().save_pretrained(save_directory, **kwargs)
        write_meta(save_directory, self.gsdit_meta)

    # ------------------------------------------------------------------ memory options
    def enable_vae_slicing(self) -> None:
        """Let the VAE encode / decode one clip of a batch at a time."""
        self.vae.enable_slicing()

    def disable_vae_slicing(self) -> None:
        self.vae.disable_slicing()

    def enable_vae_tiling(self) -> None:
        """Let the VAE encode / decode in overlapping spatial tiles (lower peak memory, tiny seams)."""
        self.vae.enable_tiling()

    def disable_vae_tiling(self) -> None:
        self.vae.disable_tiling()

    # ------------------------------------------------------------------ steps
    def check_inputs(
        self,
        guidance_video,
        prompt,
        prompt_embeds,
        negative_prompt,
        negative_prompt_embeds,
        guidance_scale: float,
        num_inference_steps: int,
        output_type: str,
    ) -> torch.Tensor:  # [B, F, 3, H, W] in [-1, 1]
        """Validate the arguments; returns the guidance video as a tensor (ValueError names the bad one)."""
        if isinstance(guidance_video, list | tuple):
            if not guidance_video:
                raise ValueError("guidance_video is an empty list")
            shapes = {tuple(v.shape) for v in guidance_video}
            if len(shapes) != 1:
                raise ValueError(
                    f"guidance_video: videos of a batch must share a shape, got {sorted(shapes)}"
                )
            video = torch.stack([frames_to_tensor(v) for v in guidance_video])
        elif isinstance(guidance_video, np.ndarray | torch.Tensor):
            video = frames_to_tensor(guidance_video)
            if video.ndim == 4:
                video = video[None]
        else:
            raise ValueError(
                f"guidance_video must be an array [F, H, W, 3] / [B, F, H, W, 3] or a list of them, got "
                f"{type(guidance_video).__name__}"
            )
        if video.ndim != 5:
            raise ValueError(
                f"guidance_video must be [F, H, W, 3] or [B, F, H, W, 3], got {tuple(video.shape)}"
            )
        b, f, _, h, w = video.shape
        stride = 2 * self.vae_scale_factor_temporal
        if (f - 1) % stride:
            raise ValueError(
                f"guidance_video has {f} frames; GS-DiT needs {stride}k+1 (e.g. 49): the causal VAE "
                "decodes an odd number of latent frames back to the same frame count"
            )
        mult = self.vae_scale_factor_spatial * self.transformer.config.patch_size
        if h % mult or w % mult:
            raise ValueError(f"guidance_video: height and width must be multiples of {mult}, got {h}x{w}")
        if prompt is not None and prompt_embeds is not None:
            raise ValueError("give prompt or prompt_embeds, not both")
        if negative_prompt is not None and negative_prompt_embeds is not None:
            raise ValueError("give negative_prompt or negative_prompt_embeds, not both")
        if prompt is not None and not isinstance(prompt, str | list):
            raise ValueError(f"prompt must be a str or a list of str, got {type(prompt).__name__}")
        if isinstance(prompt, list) and len(prompt) != b:
            raise ValueError(f"prompt: {len(prompt)} prompts for {b} guidance videos")
        for name, emb in (
            ("prompt_embeds", prompt_embeds),
            ("negative_prompt_embeds", negative_prompt_embeds),
        ):
            if emb is not None and (emb.ndim != 3 or emb.shape[0] not in (1, b)):
                raise ValueError(f"{name} must be [1 or {b}, L, D], got {tuple(emb.shape)}")
        if num_inference_steps < 1:
            raise ValueError(f"num_inference_steps must be >= 1, got {num_inference_steps}")
        if not math.isfinite(guidance_scale):
            raise ValueError(f"guidance_scale must be finite, got {guidance_scale}")
        if output_type not in ("np", "pt", "pil", "latent"):
            raise ValueError(f"output_type must be 'np', 'pt', 'pil' or 'latent', got {output_type!r}")
        return video

    def _text_embeds(self, prompts: list[str], max_len: int, device, dtype) -> torch.Tensor:
        ids = self.tokenizer(
            prompts,
            padding="max_length",
            max_length=max_len,
            truncation=True,
            add_special_tokens=True,
            return_tensors="pt",
        ).input_ids
        return self.text_encoder(ids.to(device))[0].to(device=device, dtype=dtype)

    def encode_prompt(
        self,
        prompt: str | list[str] | None,
        batch_size: int,
        do_cfg: bool,
        negative_prompt: str | list[str] | None = None,
        prompt_embeds: torch.Tensor | None = None,
        negative_prompt_embeds: torch.Tensor | None = None,
        max_sequence_length: int = 226,
        device=None,
        dtype=None,
    ) -> tuple[torch.Tensor, torch.Tensor | None]:  # [B, L, D] each
        """T5 embeddings of the prompt (None → the empty prompt) and, for CFG, of the negative prompt."""
        device = device or self._execution_device
        dtype = dtype or self.transformer.dtype

        def embed(text, given):
            if given is not None:
                return given.to(device=device, dtype=dtype).expand(batch_size, -1, -1)
            texts = [text or ""] * batch_size if not isinstance(text, list) else text
            return self._text_embeds(texts, max_sequence_length, device, dtype)

        pos = embed(prompt, prompt_embeds)
        neg = embed(negative_prompt, negative_prompt_embeds) if do_cfg else None
        return pos, neg

    @property
    def latent_norm(self) -> ChannelNorm | None:
        """The per-channel latent normalisation of the checkpoint (``gsdit.json``), None: scalar only."""
        return channel_norm_of(self.gsdit_meta)

    def to_model_latents(self, z: torch.Tensor) -> torch.Tensor:
        """Scaled VAE latents [B, T, C, h, w] → the transformer's (the checkpoint's latent norm, if any)."""
        norm = self.latent_norm
        return z if norm is None else norm.apply(z, dim=2)

    def from_model_latents(self, z: torch.Tensor) -> torch.Tensor:
        """The transformer's latents [B, T, C, h, w] → scaled VAE latents."""
        norm = self.latent_norm
        return z if norm is None else norm.invert(z, dim=2)

    def encode_guidance(self, video: torch.Tensor) -> torch.Tensor:  # [B, F, 3, H, W] -> [B, T, C, h, w]
        """Latents of guidance frames 0, 4, …, F−1, each encoded on its own (in the transformer's units)."""
        idx = guidance_frame_indices(video.shape[1], self.vae_scale_factor_temporal)
        g = encode_guidance(
            self.vae, video[:, idx], encoding=self.gsdit_meta.guidance_encoding, device=self._execution_device
        )
        return self.to_model_latents(g)

    def prepare_latents(self, shape: tuple[int, ...], dtype, device, generator, latents=None) -> torch.Tensor:
        """z_T ~ N(0, I) · init_noise_sigma, [B, T, C, h, w]."""
        if isinstance(generator, list) and len(generator) != shape[0]:
            raise ValueError(f"generator: {len(generator)} generators for a batch of {shape[0]}")
        if latents is None:
            latents = randn_tensor(shape, generator=generator, device=device, dtype=dtype)
        elif tuple(latents.shape) != tuple(shape):
            raise ValueError(f"latents must have shape {tuple(shape)}, got {tuple(latents.shape)}")
        return latents.to(device=device, dtype=dtype) * self.scheduler.init_noise_sigma

    def decode_latents(self, latents: torch.Tensor) -> torch.Tensor:  # [B, T, C, h, w] -> [B, 3, F, H, W]
        z = self.from_model_latents(latents).movedim(1, 2) / self.vae.config.scaling_factor
        return self.vae.decode(z.to(self.vae.dtype)).sample

    @torch.no_grad()
    def encode_video(self, video: torch.Tensor) -> torch.Tensor:  # [B, F, 3, H, W] -> [B, T, C, h, w]
        """Scaled posterior-mode latents of whole clips in [−1, 1] (F = 4k+1 frames → k+1 latent frames):
        what the causal VAE gives the first k+1 latent frames of any clip that starts with these frames."""
        x = video.movedim(1, 2).to(device=self._execution_device, dtype=self.vae.dtype)
        z = self.vae.encode(x).latent_dist.mode()
        return self.to_model_latents((z * self.vae.config.scaling_factor).movedim(2, 1).float())

    def _check_prefix(self, prefix: torch.Tensor, latent_shape: tuple[int, ...]) -> torch.Tensor:
        """The known prefix [B, P, C, h, w], 1 <= P < T, on the latents' grid (ValueError otherwise)."""
        b, t, *rest = latent_shape
        if prefix.ndim != 5 or prefix.shape[0] != b or list(prefix.shape[2:]) != rest:
            raise ValueError(
                f"prefix_latents must be [{b}, P, {', '.join(map(str, rest))}], got {tuple(prefix.shape)}"
            )
        if not 1 <= prefix.shape[1] < t:
            raise ValueError(
                f"prefix_latents: {prefix.shape[1]} latent frames for a window of {t}; need 1..{t - 1}"
            )
        if getattr(self.scheduler, "alphas_cumprod", None) is None:
            raise ValueError(
                f"prefix_latents need a scheduler with alphas_cumprod, got {type(self.scheduler).__name__}"
            )
        return prefix

    # ------------------------------------------------------------------ call
    @torch.no_grad()
    def __call__(
        self,
        guidance_video,
        prompt: str | list[str] | None = None,
        prompt_embeds: torch.Tensor | None = None,
        num_inference_steps: int = 50,
        guidance_scale: float = 6.0,
        generator: torch.Generator | list[torch.Generator] | None = None,
        output_type: str = "np",
        negative_prompt: str | list[str] | None = None,
        negative_prompt_embeds: torch.Tensor | None = None,
        latents: torch.Tensor | None = None,
        use_dynamic_cfg: bool = False,
        eta: float = 0.0,
        max_sequence_length: int | None = None,
        return_dict: bool = True,
        prefix_latents: torch.Tensor | None = None,
    ) -> GSDiTPipelineOutput | tuple:
        """Generate the clean video for a rendered guidance video.

        guidance_video: the render at every output frame, [F, H, W, 3] or [B, F, H, W, 3] (uint8, or float
            in [0, 1]) or a list of such [F, H, W, 3] arrays; F = 8k+1 (49 for CogVideoX), H and W multiples
            of 16. Only frames 0, 4, …, F−1 are used (one per latent frame). The output has F frames.
        prompt / prompt_embeds: text condition (default: the empty prompt); negative_prompt likewise for CFG.
        guidance_scale: CFG weight w on the text (> 1 enables CFG; the render conditions both branches).
        use_dynamic_cfg: CogVideoX's cosine schedule of w over the steps.
        latents: the initial noise z_T [B, T (+ CogVideoX 1.5 padding), C, h, w] (default: drawn from
            ``generator``).
        prefix_latents: clean latents [B, P, C, h, w] of the window's first P < T latent frames, inpainted
            at every step (module docstring); the output's first P latent frames equal them exactly.
        """
        # 1. Check inputs
        video = self.check_inputs(
            guidance_video,
            prompt,
            prompt_embeds,
            negative_prompt,
            negative_prompt_embeds,
            guidance_scale,
            num_inference_steps,
            output_type,
        )
        batch_size, num_frames, _, height, width = video.shape
        device = self._execution_device
        dtype = self.transformer.dtype
        do_cfg = guidance_scale > 1.0
        max_len = max_sequence_length or self.transformer.config.max_text_seq_length

        # 2. Encode the prompt (CFG: [negative, positive] on the batch axis)
        pos, neg = self.encode_prompt(
            prompt,
            batch_size,
            do_cfg,
            negative_prompt,
            prompt_embeds,
            negative_prompt_embeds,
            max_len,
            device,
            dtype,
        )
        text = torch.cat([neg, pos]) if do_cfg else pos

        # 3. Encode the guidance frames, one latent frame each
        g = self.encode_guidance(video).to(device=device, dtype=dtype)  # [B, T, C, h, w]
        g_in = torch.cat([g, g]) if do_cfg else g  # both CFG branches see the render

        # 4. Timesteps
        self.scheduler.set_timesteps(num_inference_steps, device=device)
        timesteps = self.scheduler.timesteps

        # 5. Initial latents z_T (CogVideoX 1.5: extra leading frames so p_t divides T, dropped at decoding)
        n_pad = temporal_padding(self.transformer.config, g.shape[1])
        g_in = pad_front(g_in, n_pad)
        shape = (batch_size, n_pad + g.shape[1], *g.shape[2:])
        latents = self.prepare_latents(shape, torch.float32, device, generator, latents)
        known = slice(n_pad, n_pad + (0 if prefix_latents is None else prefix_latents.shape[1]))
        if prefix_latents is not None:
            prefix = self._check_prefix(prefix_latents, (batch_size, *g.shape[1:])).to(device, torch.float32)
            prefix_noise = latents[:, known] / self.scheduler.init_noise_sigma  # z_T of the known frames
        rotary = rotary_embeddings(self.transformer.config, shape[1], g.shape[3], g.shape[4], device=device)
        extra_step = {}
        step_params = set(inspect.signature(self.scheduler.step).parameters)
        if "eta" in step_params:
            extra_step["eta"] = eta
        if "generator" in step_params:
            extra_step["generator"] = generator

        # 6. Denoise: z_t -> z_{t-1}
        old_x0 = None  # CogVideoXDPMScheduler's previous x0 estimate
        w = guidance_scale
        for i, t in enumerate(self.progress_bar(timesteps)):
            if prefix_latents is not None:  # the known frames, noised to t
                a_t = self.scheduler.alphas_cumprod[int(t)].expand(batch_size)
                latents[:, known] = add_noise(prefix, prefix_noise, a_t)
            z_in = torch.cat([latents, latents]) if do_cfg else latents
            z_in = self.scheduler.scale_model_input(z_in, t).to(dtype)
            pred = gsdit_forward(self.transformer, z_in, g_in, text, t.expand(z_in.shape[0]), rotary).float()
            if use_dynamic_cfg:
                w = 1 + guidance_scale * (
                    (1 - math.cos(math.pi * ((num_inference_steps - t.item()) / num_inference_steps) ** 5.0))
                    / 2
                )
            if do_cfg:
                pred_uncond, pred_text = pred.chunk(2)
                pred = pred_uncond + w * (pred_text - pred_uncond)
            if isinstance(self.scheduler, CogVideoXDPMScheduler):
                prev_t = timesteps[i - 1] if i > 0 else None
                latents, old_x0 = self.scheduler.step(
                    pred, old_x0, t, prev_t, latents, **extra_step, return_dict=False
                )
                if prefix_latents is not None:  # the multistep x0 estimate knows the prefix too
                    old_x0[:, known] = prefix
            else:
                latents = self.scheduler.step(pred, t, latents, **extra_step, return_dict=False)[0]
        if prefix_latents is not None:
            latents[:, known] = prefix

        # 7. Decode
        latents = latents[:, n_pad:]
        if output_type == "latent":
            frames = latents
        else:
            frames = self.video_processor.postprocess_video(
                self.decode_latents(latents), output_type=output_type
            )
        self.maybe_free_model_hooks()
        if not return_dict:
            return (frames,)
        return GSDiTPipelineOutput(frames=frames)
