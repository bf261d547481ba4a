"""Guidance frames and their VAE latents (GS-DiT §3.3).

CogVideoX's 3D causal VAE turns F = 4k + 1 frames into k + 1 latent frames: latent 0 encodes frame 0 alone,
latent j ≥ 1 encodes frames 4j−3 … 4j. GS-DiT renders the pseudo 4D Gaussian field at frames 0, 4, …, F−1
(13 frames for F = 49) and encodes each of them *on its own*, so guidance latent j comes from rendered frame
4j and lines up with video latent j.

How a single frame is encoded (``guidance_encoding``):

* ``"single"`` (default): each rendered frame is a 1-frame clip for the VAE, which yields exactly one latent
  frame. The paper pads 3 dummy frames in front of each rendered frame and encodes the 4-frame group. With
  CogVideoX's VAE the two are the same computation when the dummies are copies of the frame: every causal
  convolution pads time by repeating the first frame, group norms see the same statistics on a
  time-constant clip, and the temporal average-pooling of identical frames returns the frame, so
  ``E([f]) = E([f, f, f, f])`` (checked in tests/test_dit.py to float rounding, ~1e-6). The 1-frame form
  costs a quarter of the compute and is the VAE's own image mode (how CogVideoX image-to-video encodes
  its image).
* ``"pad3-black"``: the literal 4-frame group with three black dummy frames in front, ``E([0, 0, 0, f])``;
  a different latent (the dummies leak into the temporal pooling). Offered for ablations only.

Latents are the posterior mode (mean) times the VAE's ``scaling_factor``, as CogVideoX-Fun does for its
control video: guidance is a condition and should not be noisy. Training and inference must use the same
encoding; it is stored in the dataset cache and in the checkpoint's ``gsdit.json``.

Layout conventions: pixel videos are [B, F, 3, H, W] in [−1, 1]; latents are [B, T, C, h, w] (frames before
channels, the layout of ``CogVideoXTransformer3DModel``); the VAE itself works on [B, 3, F, H, W].
"""

from __future__ import annotations

import numpy as np
import torch

__all__ = [
    "GUIDANCE_ENCODINGS",
    "guidance_frame_indices",
    "frames_to_tensor",
    "encode_guidance",
    "safe_chunk",
    "SAFE_CONV_GIB",
    "encode_video_posterior",
    "sample_video_latents",
]

GUIDANCE_ENCODINGS = ("single", "pad3-black")


def guidance_frame_indices(num_frames: int, stride: int = 4) -> np.ndarray:
    """Frames 0, stride, 2·stride, …, num_frames − 1 (num_frames must be stride·k + 1)."""
    if num_frames < 1 or (num_frames - 1) % stride != 0:
        raise ValueError(
            f"num_frames={num_frames}: the causal VAE needs {stride}k+1 frames (e.g. 49 -> 13 latent frames)"
        )
    return np.arange(0, num_frames, stride)


def frames_to_tensor(frames: np.ndarray | torch.Tensor) -> torch.Tensor:
    """[..., F, H, W, 3] uint8 (0–255) or float (0–1) frames → float32 [..., F, 3, H, W] in [−1, 1]."""
    if isinstance(frames, np.ndarray):
        is_uint8 = frames.dtype == np.uint8
        if not is_uint8 and not np.issubdtype(frames.dtype, np.floating):
            raise ValueError(f"frames must be uint8 or float, got dtype {frames.dtype}")
        x = torch.from_numpy(np.ascontiguousarray(frames))
    else:
        is_uint8 = frames.dtype == torch.uint8
        x = frames
    if x.ndim < 4 or x.shape[-1] != 3:
        raise ValueError(f"frames must have shape [..., F, H, W, 3], got {tuple(x.shape)}")
    x = x.float() / 255.0 if is_uint8 else x.float()
    if not is_uint8:
        if not torch.isfinite(x).all():
            raise ValueError("frames contain non-finite values")
        lo, hi = float(x.min()), float(x.max())
        if lo < 0.0 or hi > 1.0:
            raise ValueError(f"float frames must lie in [0, 1], got range [{lo:.3g}, {hi:.3g}]")
    return (x * 2.0 - 1.0).movedim(-1, -3).contiguous()


def _vae_scaling(vae) -> float:
    return float(vae.config.scaling_factor)


@torch.no_grad()
def encode_guidance(
    vae,
    guidance: torch.Tensor,  # [B, T, 3, H, W] in [-1, 1]: the rendered frames 0, 4, ..., F-1 only
    encoding: str = "single",
    chunk_frames: int | None = None,
    device: torch.device | str | None = None,
) -> torch.Tensor:  # [B, T, C, h, w] scaled latents
    """Encode each guidance frame on its own (see module docstring) into one latent frame.

    The B·T frames are encoded as one batch of clips, ``chunk_frames`` clips at a time (None: as many as
    :func:`safe_chunk` allows: diffusers' CogVideoX convolutions split an input of more than 2 Gi elements
    ×2 bytes along time, which a batch of 1-frame clips cannot survive — 13 guidance frames at 480×720 would
    raise).
    With ``vae.enable_slicing()`` the VAE itself goes clip by clip; with ``vae.enable_tiling()`` each clip
    is encoded in overlapping spatial tiles. Runs in the VAE's dtype on ``device`` (default: the VAE's;
    with CPU offload, the pipeline's execution device, where the offload hook moves the VAE).
    """
    if encoding not in GUIDANCE_ENCODINGS:
        raise ValueError(f"guidance encoding must be one of {GUIDANCE_ENCODINGS}, got {encoding!r}")
    assert guidance.ndim == 5 and guidance.shape[2] == 3, guidance.shape
    b, t, _, h, w = guidance.shape
    clips = guidance.reshape(b * t, 3, 1, h, w)  # one 1-frame clip per rendered frame
    if encoding == "pad3-black":
        clips = torch.cat([torch.full_like(clips, -1.0).expand(-1, -1, 3, -1, -1), clips], dim=2)
    clips = clips.to(device=device or vae.device, dtype=vae.dtype)
    step = chunk_frames or safe_chunk(vae, h, w, clips.shape[2])
    latents = [vae.encode(clips[i : i + step]).latent_dist.mode() for i in range(0, clips.shape[0], step)]
    lat = torch.cat(latents)  # [B*T, C, 1, h, w]
    assert lat.shape[2] == 1, lat.shape
    return (lat[:, :, 0] * _vae_scaling(vae)).reshape(b, t, *lat.shape[1:2], *lat.shape[3:])


SAFE_CONV_GIB = 2.0
"""diffusers' ``CogVideoXSafeConv3d`` splits its input along time above this many GiB (elements × 2 bytes)."""


def safe_chunk(vae, height: int, width: int, frames: int = 1) -> int:
    """The most ``frames``-frame clips of ``height``×``width`` one VAE encoder call can take while every
    encoder convolution's input stays within :data:`SAFE_CONV_GIB` (the causal convolutions pad time by
    2 frames): at block i the input has ``block_out_channels[i]`` channels at 1/2^i of the size."""
    channels = [3, *getattr(vae.config, "block_out_channels", (128,))]
    per_clip = 0
    for i, c in enumerate(channels):
        s = 2 ** max(i - 1, 0)  # conv_in and block 0 run at full size, block i at 1/2^i
        per_clip = max(per_clip, c * (frames + 2) * -(-height // s) * -(-width // s))
    return max(1, int(SAFE_CONV_GIB * 1024**3 / 2 // per_clip))


@torch.no_grad()
def encode_video_posterior(
    vae,
    video: torch.Tensor,  # [B, F, 3, H, W] in [-1, 1]
) -> torch.Tensor:  # [B, T, 2C, h, w]: posterior mean and log-variance on channels
    """The VAE posterior of whole videos (F = 4k+1 frames → k+1 latent frames), kept unsampled for caching."""
    x = video.movedim(1, 2).to(device=vae.device, dtype=vae.dtype)  # [B, 3, F, H, W]
    params = vae.encode(x).latent_dist.parameters  # [B, 2C, T, h, w]
    return params.movedim(2, 1).contiguous()


def sample_video_latents(
    posterior: torch.Tensor,  # [B, T, 2C, h, w]
    scaling_factor: float,
    generator: torch.Generator | None = None,
    sample: bool = True,
) -> torch.Tensor:  # [B, T, C, h, w]
    """x_0 = scaling · (μ + σ·ε) (a draw from the posterior, as CogVideoX training does) or scaling · μ."""
    from diffusers.models.autoencoders.vae import DiagonalGaussianDistribution

    dist = DiagonalGaussianDistribution(posterior.movedim(1, 2))
    z = dist.sample(generator=generator) if sample else dist.mode()
    return z.movedim(2, 1) * scaling_factor
