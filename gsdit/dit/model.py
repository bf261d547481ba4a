"""The GS-DiT denoiser call and its training objective (GS-DiT §3.3).

GS-DiT's denoiser is CogVideoX's transformer fed with the guidance latents g concatenated to the noisy
latents z_t on the channel axis, ``ε̂/v̂ = D([z_t, g], c_text, t)``. :func:`gsdit_forward` makes that call
(and the 3D rotary embeddings CogVideoX-5b / 1.5 need); :func:`diffusion_loss` is the training objective of
the checkpoint's scheduler.

Objective. With ᾱ_t from the scheduler (CogVideoX: scaled-linear betas rescaled to zero terminal SNR, then
the SNR shift ᾱ ← ᾱ / (s − (s−1)·ᾱ), s = 3 for 2B), z_t = √ᾱ_t · x_0 + √(1−ᾱ_t) · ε, and the target is
the original video's latents x_0:

* ``v_prediction`` (CogVideoX): x̂_0 = √ᾱ_t · z_t − √(1−ᾱ_t) · v̂ and L = E[ ||x̂_0 − x_0||² / (1 − ᾱ_t) ],
  which is exactly the v-loss E||v̂ − v||², v = √ᾱ_t · ε − √(1−ᾱ_t) · x_0 (CogVideoX's own fine-tuning loss);
* ``epsilon`` (the paper's written form): L = E||ε̂ − ε||²;
* ``sample``: L = E||x̂_0 − x_0||².
"""

from __future__ import annotations

import torch

__all__ = [
    "temporal_padding",
    "pad_front",
    "rotary_embeddings",
    "gsdit_forward",
    "add_noise",
    "diffusion_loss",
]


def _fit_grid(grid_h: int, grid_w: int, base_h: int, base_w: int) -> tuple[tuple[int, int], tuple[int, int]]:
    """Crop box of a (grid_h, grid_w) token grid fitted, aspect kept, into the (base_h, base_w) grid."""
    if grid_h / grid_w > base_h / base_w:  # taller than the base grid: full height
        fit_h, fit_w = base_h, int(round(base_h / grid_h * grid_w))
    else:  # wider: full width
        fit_h, fit_w = int(round(base_w / grid_w * grid_h)), base_w
    top, left = int(round((base_h - fit_h) / 2.0)), int(round((base_w - fit_w) / 2.0))
    return (top, left), (top + fit_h, left + fit_w)


def temporal_padding(config, latent_frames: int) -> int:
    """Latent frames to prepend so a CogVideoX 1.5 transformer's temporal patch p_t divides T (0 for 1.0)."""
    p_t = config.patch_size_t
    return (-latent_frames) % p_t if p_t else 0


def pad_front(x: torch.Tensor, n: int) -> torch.Tensor:  # [B, T, ...] -> [B, n + T, ...]
    """Prepend ``n`` copies of the first latent frame: CogVideoX 1.5's convention for T % p_t != 0.

    Training pads video and guidance latents this way; the pipeline pads the guidance this way and the noise
    with extra noise frames, and drops the first ``n`` latent frames before decoding (as CogVideoX 1.5's
    own pipeline does), so the output keeps the input's frame count.
    """
    if n == 0:
        return x
    return torch.cat([x[:, :1].expand(-1, n, *x.shape[2:]), x], dim=1)


def rotary_embeddings(
    config,  # CogVideoXTransformer3DModel.config
    latent_frames: int,
    latent_height: int,
    latent_width: int,
    device: torch.device | str | None = None,
) -> tuple[torch.Tensor, torch.Tensor] | None:
    """CogVideoX's 3D RoPE (cos, sin) for a latent video, or None for models with sin-cos position tables.

    CogVideoX 1.0 (5B) fits the token grid into the training grid (sample size / patch) and interpolates
    positions over it; 1.5 slices positions from a grid of the training size and uses ⌈T / p_t⌉ time steps.
    """
    if not config.use_rotary_positional_embeddings:
        return None
    from diffusers.models.embeddings import get_3d_rotary_pos_embed

    p, p_t = config.patch_size, config.patch_size_t
    grid_h, grid_w = latent_height // p, latent_width // p
    base_h, base_w = config.sample_height // p, config.sample_width // p
    if p_t is None:
        return get_3d_rotary_pos_embed(
            embed_dim=config.attention_head_dim,
            crops_coords=_fit_grid(grid_h, grid_w, base_h, base_w),
            grid_size=(grid_h, grid_w),
            temporal_size=latent_frames,
            device=device,
        )
    return get_3d_rotary_pos_embed(
        embed_dim=config.attention_head_dim,
        crops_coords=None,
        grid_size=(grid_h, grid_w),
        temporal_size=(latent_frames + p_t - 1) // p_t,
        grid_type="slice",
        max_size=(max(base_h, grid_h), max(base_w, grid_w)),
        device=device,
    )


def gsdit_forward(
    transformer,
    noisy_latents: torch.Tensor,  # [B, T, C, h, w]  z_t
    guidance_latents: torch.Tensor,  # [B, T, C_g, h, w]  g
    prompt_embeds: torch.Tensor,  # [B, L, D_text]
    timesteps: torch.Tensor,  # [B]
    image_rotary_emb: tuple[torch.Tensor, torch.Tensor] | None = None,
    use_ofs: bool | None = None,
) -> torch.Tensor:  # [B, T, C, h, w]: the scheduler's prediction (v for CogVideoX)
    """One denoiser evaluation D([z_t, g], c, t) of the widened transformer.

    ``transformer`` may be wrapped (DDP, DeepSpeed, FSDP); ``use_ofs`` (whether the model has the
    CogVideoX 1.5 "ofs" embedding) is then given by the caller, else read from ``transformer.config``.
    """
    assert noisy_latents.shape[:2] == guidance_latents.shape[:2], (
        noisy_latents.shape,
        guidance_latents.shape,
    )
    assert noisy_latents.shape[3:] == guidance_latents.shape[3:], (
        noisy_latents.shape,
        guidance_latents.shape,
    )
    hidden = torch.cat([noisy_latents, guidance_latents.to(noisy_latents.dtype)], dim=2)
    if use_ofs is None:
        use_ofs = bool(getattr(transformer.config, "ofs_embed_dim", None))
    # CogVideoX 1.5 bases with an "ofs" embedding get the value their own pipeline passes
    ofs = hidden.new_full((hidden.shape[0],), 2.0) if use_ofs else None
    return transformer(
        hidden_states=hidden,
        encoder_hidden_states=prompt_embeds,
        timestep=timesteps,
        ofs=ofs,
        image_rotary_emb=image_rotary_emb,
        return_dict=False,
    )[0]


def _bcast(a: torch.Tensor, like: torch.Tensor) -> torch.Tensor:
    return a.to(device=like.device, dtype=torch.float32).reshape(-1, *([1] * (like.ndim - 1)))


def add_noise(
    x0: torch.Tensor,  # [B, ...]
    noise: torch.Tensor,  # [B, ...]
    alphas_cumprod_t: torch.Tensor,  # [B]  ᾱ_t
) -> torch.Tensor:
    """z_t = √ᾱ_t · x_0 + √(1−ᾱ_t) · ε (computed in float32, returned in x0's dtype)."""
    a = _bcast(alphas_cumprod_t, x0)
    return (a.sqrt() * x0.float() + (1 - a).sqrt() * noise.float()).to(x0.dtype)


def diffusion_loss(
    model_output: torch.Tensor,  # [B, ...] prediction of the type below
    x0: torch.Tensor,  # [B, ...] clean latents (the original video)
    noise: torch.Tensor,  # [B, ...] ε
    noisy: torch.Tensor,  # [B, ...] z_t
    alphas_cumprod_t: torch.Tensor,  # [B]
    prediction_type: str,
) -> torch.Tensor:  # [B] per-sample loss
    """The scheduler's diffusion objective (module docstring), per sample, in float32."""
    pred, x0, noise, noisy = model_output.float(), x0.float(), noise.float(), noisy.float()
    a = _bcast(alphas_cumprod_t, x0)
    if prediction_type == "v_prediction":
        x0_hat = a.sqrt() * noisy - (1 - a).sqrt() * pred
        err = (x0_hat - x0) ** 2 / (1 - a)
    elif prediction_type == "epsilon":
        err = (pred - noise) ** 2
    elif prediction_type == "sample":
        err = (pred - x0) ** 2
    else:
        raise ValueError(f"unsupported scheduler prediction_type {prediction_type!r}")
    return err.flatten(1).mean(1)
