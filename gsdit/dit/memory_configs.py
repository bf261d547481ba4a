"""The published configurations of CogVideoX-2b, CogVideoX-5b and CogVideoX1.5-5B, written out.

Each dict holds the values of a component's ``config.json`` in the hub repository (``THUDM/CogVideoX-2b``,
``THUDM/CogVideoX-5b``, ``THUDM/CogVideoX1.5-5B``; text-to-video versions), without the ``_class_name`` /
``_diffusers_version`` bookkeeping. They were reconstructed here, without the hub, from diffusers' conversion
script (``scripts/convert_cogvideox_to_diffusers.py``: which arguments differ between 2b, 5b and 1.5) and the
library defaults; a key a hub file omits takes diffusers' default, which is the value written here.

What differs between the three (everything else is equal):

* transformer heads × layers: 30 × 30 (2b), 48 × 42 (5b, 1.5-5B); width heads · 64 = 1920 / 3072;
* positions: a sin-cos table (2b), 3D RoPE (5b, 1.5-5B: ``use_rotary_positional_embeddings``);
* CogVideoX 1.5: temporal patch ``patch_size_t = 2`` (the patch embedding becomes an ``nn.Linear`` over
  16·2·2·2 features), ``patch_bias = false``, ``sample_frames`` 81 and ``sample_height`` / ``sample_width``
  300 / 300 (1.0: 49 and 60 / 90, the latent size of 480 × 720);
* VAE ``scaling_factor``: 1.15258426 (2b), 0.7 (5b, 1.5-5B; 1.5 also ``invert_scale_latents``);
* native video: 49 × 480 × 720 (2b, 5b), 81 × 768 × 1360 (1.5-5B).

All three use the same VAE architecture and the same text encoder (google/t5-v1_1-xxl, encoder only, 226
tokens). The sample sizes change no parameter count (the 2b's sin-cos table is a non-persistent buffer; RoPE
has no table). diffusers builds 1.5's patch projection as ``nn.Linear(16·2·2·2, 3072)`` with a bias whatever
``patch_bias`` says (3 072 parameters; diffusers 0.43). The image-to-video checkpoints (in_channels 32, 1.5's
``ofs_embed_dim``) are not described: GS-DiT starts from the text-to-video bases.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = [
    "TRANSFORMER_2B",
    "TRANSFORMER_5B",
    "TRANSFORMER_1_5_5B",
    "VAE_2B",
    "VAE_5B",
    "VAE_1_5_5B",
    "T5_V1_1_XXL",
    "ModelConfigs",
    "MODELS",
]

# THUDM/CogVideoX-2b transformer/config.json
TRANSFORMER_2B = {
    "activation_fn": "gelu-approximate",
    "attention_bias": True,
    "attention_head_dim": 64,
    "dropout": 0.0,
    "flip_sin_to_cos": True,
    "freq_shift": 0,
    "in_channels": 16,
    "max_text_seq_length": 226,
    "norm_elementwise_affine": True,
    "norm_eps": 1e-05,
    "num_attention_heads": 30,
    "num_layers": 30,
    "out_channels": 16,
    "patch_size": 2,
    "sample_frames": 49,
    "sample_height": 60,
    "sample_width": 90,
    "spatial_interpolation_scale": 1.875,
    "temporal_compression_ratio": 4,
    "temporal_interpolation_scale": 1.0,
    "text_embed_dim": 4096,
    "time_embed_dim": 512,
    "timestep_activation_fn": "silu",
    "use_rotary_positional_embeddings": False,
}

# THUDM/CogVideoX-5b transformer/config.json
TRANSFORMER_5B = {
    "activation_fn": "gelu-approximate",
    "attention_bias": True,
    "attention_head_dim": 64,
    "dropout": 0.0,
    "flip_sin_to_cos": True,
    "freq_shift": 0,
    "in_channels": 16,
    "max_text_seq_length": 226,
    "norm_elementwise_affine": True,
    "norm_eps": 1e-05,
    "num_attention_heads": 48,
    "num_layers": 42,
    "out_channels": 16,
    "patch_size": 2,
    "sample_frames": 49,
    "sample_height": 60,
    "sample_width": 90,
    "spatial_interpolation_scale": 1.875,
    "temporal_compression_ratio": 4,
    "temporal_interpolation_scale": 1.0,
    "text_embed_dim": 4096,
    "time_embed_dim": 512,
    "timestep_activation_fn": "silu",
    "use_learned_positional_embeddings": False,
    "use_rotary_positional_embeddings": True,
}

# THUDM/CogVideoX1.5-5B transformer/config.json
TRANSFORMER_1_5_5B = {
    "activation_fn": "gelu-approximate",
    "attention_bias": True,
    "attention_head_dim": 64,
    "dropout": 0.0,
    "flip_sin_to_cos": True,
    "freq_shift": 0,
    "in_channels": 16,
    "max_text_seq_length": 226,
    "norm_elementwise_affine": True,
    "norm_eps": 1e-05,
    "num_attention_heads": 48,
    "num_layers": 42,
    "out_channels": 16,
    "patch_bias": False,
    "patch_size": 2,
    "patch_size_t": 2,
    "sample_frames": 81,
    "sample_height": 300,
    "sample_width": 300,
    "spatial_interpolation_scale": 1.875,
    "temporal_compression_ratio": 4,
    "temporal_interpolation_scale": 1.0,
    "text_embed_dim": 4096,
    "time_embed_dim": 512,
    "timestep_activation_fn": "silu",
    "use_learned_positional_embeddings": False,
    "use_rotary_positional_embeddings": True,
}

# THUDM/CogVideoX-2b vae/config.json
VAE_2B = {
    "act_fn": "silu",
    "block_out_channels": [128, 256, 256, 512],
    "down_block_types": ["CogVideoXDownBlock3D"] * 4,
    "force_upcast": True,
    "in_channels": 3,
    "latent_channels": 16,
    "latents_mean": None,
    "latents_std": None,
    "layers_per_block": 3,
    "norm_eps": 1e-06,
    "norm_num_groups": 32,
    "out_channels": 3,
    "sample_height": 480,
    "sample_width": 720,
    "scaling_factor": 1.15258426,
    "shift_factor": None,
    "temporal_compression_ratio": 4,
    "up_block_types": ["CogVideoXUpBlock3D"] * 4,
    "use_post_quant_conv": False,
    "use_quant_conv": False,
}

# THUDM/CogVideoX-5b vae/config.json
VAE_5B = {**VAE_2B, "scaling_factor": 0.7}

# THUDM/CogVideoX1.5-5B vae/config.json
VAE_1_5_5B = {**VAE_5B, "invert_scale_latents": True}

# text_encoder/config.json of all three (google/t5-v1_1-xxl; CogVideoX loads it as T5EncoderModel)
T5_V1_1_XXL = {
    "architectures": ["T5EncoderModel"],
    "d_ff": 10240,
    "d_kv": 64,
    "d_model": 4096,
    "decoder_start_token_id": 0,
    "dense_act_fn": "gelu_new",
    "dropout_rate": 0.1,
    "eos_token_id": 1,
    "feed_forward_proj": "gated-gelu",
    "initializer_factor": 1.0,
    "is_encoder_decoder": True,
    "is_gated_act": True,
    "layer_norm_epsilon": 1e-06,
    "model_type": "t5",
    "num_decoder_layers": 24,
    "num_heads": 64,
    "num_layers": 24,
    "output_past": True,
    "pad_token_id": 0,
    "relative_attention_max_distance": 128,
    "relative_attention_num_buckets": 32,
    "tie_word_embeddings": False,
    "torch_dtype": "bfloat16",
    "use_cache": True,
    "vocab_size": 32128,
}


@dataclass(frozen=True)
class ModelConfigs:
    """One CogVideoX base: its components' configs and its native video size (frames, height, width)."""

    name: str
    hub_id: str
    transformer: dict
    vae: dict
    text_encoder: dict
    native: tuple[int, int, int]
    max_text_len: int = 226  # tokens the pipeline pads prompts to

    def __post_init__(self) -> None:
        # frozen dataclass over dicts: keep private copies so a caller cannot edit the published values
        for name in ("transformer", "vae", "text_encoder"):
            object.__setattr__(self, name, dict(getattr(self, name)))


MODELS: dict[str, ModelConfigs] = {
    "2b": ModelConfigs("2b", "THUDM/CogVideoX-2b", TRANSFORMER_2B, VAE_2B, T5_V1_1_XXL, (49, 480, 720)),
    "5b": ModelConfigs("5b", "THUDM/CogVideoX-5b", TRANSFORMER_5B, VAE_5B, T5_V1_1_XXL, (49, 480, 720)),
    "1.5-5b": ModelConfigs(
        "1.5-5b", "THUDM/CogVideoX1.5-5B", TRANSFORMER_1_5_5B, VAE_1_5_5B, T5_V1_1_XXL, (81, 768, 1360)
    ),
}
