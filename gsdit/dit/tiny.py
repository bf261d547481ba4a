"""Tiny randomly initialised CogVideoX components, built offline, for tests and the ``tiny-cpu`` preset.

No CogVideoX weights can be downloaded here, so every code path (widening, training, the pipeline, save /
load) is proven with components of CogVideoX's architecture at toy sizes: a 1–2 layer
``CogVideoXTransformer3DModel`` with 8-dim heads, an ``AutoencoderKLCogVideoX`` with 8 channels per block
(same ×8 spatial / ×4 temporal compression as the real VAE), a one-layer ``T5EncoderModel`` and a
``T5Tokenizer`` whose Unigram vocabulary (characters plus a few words) is built in memory with the
``tokenizers`` backend — no sentencepiece model, no hub. The scheduler is CogVideoX-2b's
``CogVideoXDDIMScheduler`` configuration (v-prediction, SNR shift 3, zero terminal SNR, trailing spacing).
"""

from __future__ import annotations

import dataclasses
import json
import string
from dataclasses import dataclass
from pathlib import Path

import torch

from gsdit.dit.widen import widen_patch_embed
from gsdit.io.atomic import atomic_dir

__all__ = [
    "TinySpec",
    "COGVIDEOX_2B_SCHEDULER",
    "tiny_tokenizer",
    "tiny_components",
    "save_tiny_base",
    "save_tiny_gsdit",
]

# CogVideoX-2b's scheduler_config.json values (THUDM/CogVideoX-2b, diffusers layout).
COGVIDEOX_2B_SCHEDULER = dict(
    num_train_timesteps=1000,
    beta_start=0.00085,
    beta_end=0.012,
    beta_schedule="scaled_linear",
    clip_sample=False,
    set_alpha_to_one=True,
    steps_offset=0,
    prediction_type="v_prediction",
    clip_sample_range=1.0,
    sample_max_value=1.0,
    timestep_spacing="trailing",
    rescale_betas_zero_snr=True,
    snr_shift_scale=3.0,
)

_WORDS = (
    "a the of and in on with at to is are moving walking running camera video scene person man woman "
    "dog cat car tree street room sky water red green blue white black small large slowly quickly"
).split()


@dataclass(frozen=True)
class TinySpec:
    """Sizes of the tiny components (pixel sizes must be multiples of 16 = VAE ×8 · patch 2)."""

    latent_channels: int = 4  # VAE latent channels C (16 in CogVideoX)
    vae_block_channels: tuple[int, ...] = (8, 8, 8, 8)  # 4 blocks: ×8 spatial, ×4 temporal, like the real VAE
    vae_temporal: int = (
        4  # temporal compression of the random VAE (4 like CogVideoX's; 2 as train_vae temporal=2)
    )
    text_dim: int = 32  # T5 d_model = transformer text_embed_dim (4096 in CogVideoX)
    text_layers: int = 1  # T5 encoder layers
    max_text_len: int = 16  # tokens per prompt (226 in CogVideoX)
    num_layers: int = 2  # transformer blocks (30 in CogVideoX-2b)
    num_heads: int = 4  # attention heads (30 in CogVideoX-2b)
    head_dim: int = 8  # channels per head (64 in CogVideoX)
    time_embed_dim: int = 16  # timestep embedding width (512 in CogVideoX)
    sample_height: int = 4  # default latent height of the transformer's positional table
    sample_width: int = 4  # default latent width
    sample_frames: int = 9  # default pixel frame count ((T_lat - 1)·4 + 1, as diffusers counts it)
    rotary: bool = False  # 3D RoPE instead of sin-cos tables (CogVideoX-5b style)
    patch_size: int = 2  # spatial patch of the transformer (2 in CogVideoX)
    patch_size_t: int | None = None  # temporal patch (CogVideoX 1.5 uses 2)


def tiny_tokenizer(max_length: int = 16):
    """A ``T5Tokenizer`` with a small in-memory Unigram vocabulary: pad=0, eos=1, unk=2."""
    from transformers import T5Tokenizer

    chars = string.ascii_letters + string.digits + string.punctuation
    vocab = [("<pad>", 0.0), ("</s>", 0.0), ("<unk>", 0.0), ("\u2581", -2.0)]
    vocab += [(c, -3.0) for c in chars]
    vocab += [("\u2581" + w, -1.0) for w in _WORDS]
    tok = T5Tokenizer(vocab=vocab, extra_ids=0)
    tok.model_max_length = max_length
    return tok


def tiny_components(spec: TinySpec = TinySpec(), seed: int = 0, vae=None) -> dict:
    """Tiny base CogVideoX components (transformer not widened), deterministic in ``seed``.

    ``vae``: an ``AutoencoderKLCogVideoX`` to use instead of the tiny random one (e.g. a trained small VAE);
    its ``latent_channels`` must equal ``spec.latent_channels``.
    """
    from diffusers import AutoencoderKLCogVideoX, CogVideoXDDIMScheduler, CogVideoXTransformer3DModel
    from transformers import T5Config, T5EncoderModel

    tokenizer = tiny_tokenizer(spec.max_text_len)
    torch.manual_seed(seed)
    n_blocks = len(spec.vae_block_channels)
    if vae is not None and int(vae.config.latent_channels) != spec.latent_channels:
        raise ValueError(f"vae has {vae.config.latent_channels} latent channels, spec {spec.latent_channels}")
    vae = (
        vae
        if vae is not None
        else AutoencoderKLCogVideoX(
            in_channels=3,
            out_channels=3,
            down_block_types=("CogVideoXDownBlock3D",) * n_blocks,
            up_block_types=("CogVideoXUpBlock3D",) * n_blocks,
            block_out_channels=spec.vae_block_channels,
            latent_channels=spec.latent_channels,
            layers_per_block=1,
            norm_num_groups=2,
            temporal_compression_ratio=spec.vae_temporal,
            sample_height=spec.sample_height * 8,
            sample_width=spec.sample_width * 8,
        )
    )
    torch.manual_seed(seed + 1)
    t5_config = T5Config(
        vocab_size=len(tokenizer),
        d_model=spec.text_dim,
        d_kv=8,
        d_ff=2 * spec.text_dim,
        num_layers=spec.text_layers,
        num_heads=spec.text_dim // 8,
        relative_attention_num_buckets=8,
        dropout_rate=0.0,
        pad_token_id=tokenizer.pad_token_id,
        eos_token_id=tokenizer.eos_token_id,
        decoder_start_token_id=tokenizer.pad_token_id,
    )
    text_encoder = T5EncoderModel(t5_config).eval()
    torch.manual_seed(seed + 2)
    transformer = CogVideoXTransformer3DModel(
        num_attention_heads=spec.num_heads,
        attention_head_dim=spec.head_dim,
        in_channels=spec.latent_channels,
        out_channels=spec.latent_channels,
        time_embed_dim=spec.time_embed_dim,
        text_embed_dim=spec.text_dim,
        num_layers=spec.num_layers,
        sample_width=spec.sample_width,
        sample_height=spec.sample_height,
        sample_frames=spec.sample_frames,
        patch_size=spec.patch_size,
        patch_size_t=spec.patch_size_t,
        temporal_compression_ratio=int(vae.config.temporal_compression_ratio),
        max_text_seq_length=spec.max_text_len,
        use_rotary_positional_embeddings=spec.rotary,
    )
    scheduler = CogVideoXDDIMScheduler(**COGVIDEOX_2B_SCHEDULER)
    return dict(
        vae=vae, text_encoder=text_encoder, tokenizer=tokenizer, transformer=transformer, scheduler=scheduler
    )


def save_tiny_base(out_dir: str | Path, spec: TinySpec = TinySpec(), seed: int = 0, vae=None) -> Path:
    """Save tiny base components as a diffusers ``CogVideoXPipeline`` directory (a real base's layout);
    ``vae`` as in :func:`tiny_components`."""
    from diffusers import CogVideoXPipeline

    out_dir = Path(out_dir)
    with atomic_dir(out_dir) as tmp:
        CogVideoXPipeline(**tiny_components(spec, seed, vae)).save_pretrained(tmp)
        (tmp / "tiny_spec.json").write_text(_spec_json(spec))
    return out_dir


def save_tiny_gsdit(out_dir: str | Path, spec: TinySpec = TinySpec(), seed: int = 0) -> Path:
    """Save a complete tiny GS-DiT pipeline (transformer widened by the latent channels, zero-initialised)."""
    from gsdit.dit.pipeline import GSDiTPipeline  # imports diffusers (seconds): only when saving one

    parts = tiny_components(spec, seed)
    widen_patch_embed(parts["transformer"], extra_channels=spec.latent_channels)
    out_dir = Path(out_dir)
    with atomic_dir(out_dir) as tmp:
        GSDiTPipeline(**parts).save_pretrained(tmp)
    return out_dir


def _spec_json(spec: TinySpec) -> str:
    return json.dumps(dataclasses.asdict(spec), indent=2)
