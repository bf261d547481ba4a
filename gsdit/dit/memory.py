"""Parameter counts and weight bytes of CogVideoX's components, from models built on the meta device.

The components of a base (:data:`gsdit.dit.memory_configs.MODELS`) are instantiated from their published
configs inside ``torch.device("meta")``: the real diffusers / transformers classes, every parameter with its
true shape and no storage, nothing read from the hub, a fraction of a second per model. Counting them gives
the exact parameter counts of the checkpoints (the 2b transformer has 1 693 783 872 parameters, its T5-XXL
encoder 4 762 310 656), and bytes per dtype follow by multiplication:

* ``fp32`` 4, ``bf16`` 2 bytes per parameter and per floating buffer (the 2b's sin-cos position table,
  which ``.to(dtype)`` casts along);
* ``fp16``: 2 bytes, except the parameters a model keeps in fp32 when ``from_pretrained`` loads it in fp16
  (its ``_keep_in_fp32_modules``: T5's ``wo`` projections, 1.0B of its 4.76B parameters; transformers
  applies this to fp16 only, not to bf16);
* ``int8/fp8``: weight-only quantisation as torchao / optimum-quanto apply it by default — the weights of
  ``nn.Linear`` layers at 1 byte, everything else (embeddings, convolutions, norms, biases, buffers) kept in
  bf16; per-channel scales (≈ 2 bytes per output row, < 0.1 %) are not counted. This module only counts:
  it ships no quantisation.

GS-DiT's transformer is the base one widened by :func:`gsdit.dit.widen.widen_patch_embed` (16 guidance
channels: 16·p·p·D more parameters for CogVideoX 1.0, 16·p_t·p·p·D for 1.5). The peak-memory estimates
built on these counts are in :mod:`gsdit.dit.memory_estimate`.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import torch
from torch import nn

from gsdit.dit.memory_configs import MODELS, ModelConfigs
from gsdit.errors import InputError

__all__ = [
    "DTYPE_BYTES",
    "ComponentCount",
    "meta_transformer",
    "meta_vae",
    "meta_text_encoder",
    "count_module",
    "model_configs",
    "component_counts",
    "GUIDANCE_CHANNELS",
]

GUIDANCE_CHANNELS = 16  # GS-DiT: the guidance latents have the VAE's 16 channels
DTYPE_BYTES = {"fp32": 4, "bf16": 2, "fp16": 2, "int8/fp8": 1}  # int8/fp8: nn.Linear weights only


@dataclass(frozen=True)
class ComponentCount:
    """Sizes of one component. ``params`` counts each shared parameter once (T5's tied embedding)."""

    name: str
    params: int  # parameters
    buffer_elems: int  # elements of floating-point buffers (cast with the model's dtype)
    linear_weight_params: int  # parameters in nn.Linear weights (what weight-only int8/fp8 quantises)
    fp16_kept_fp32_params: int  # parameters from_pretrained keeps in fp32 when loading in fp16
    largest_module: str  # the module holding the most parameters of its own (not its children's)
    largest_module_params: int

    def weight_bytes(self, dtype: str = "bf16") -> int:
        """Bytes of the parameters and floating buffers in ``dtype`` (a key of :data:`DTYPE_BYTES`)."""
        if dtype not in DTYPE_BYTES:
            raise InputError(f"dtype must be one of {', '.join(DTYPE_BYTES)}, got {dtype!r}")
        if dtype == "int8/fp8":
            rest = self.params - self.linear_weight_params + self.buffer_elems
            return self.linear_weight_params + 2 * rest
        if dtype == "fp16":
            return 2 * (self.params + self.buffer_elems) + 2 * self.fp16_kept_fp32_params
        return DTYPE_BYTES[dtype] * (self.params + self.buffer_elems)

    def to_dict(self) -> dict:
        d = asdict(self)
        d["bytes"] = {dt: self.weight_bytes(dt) for dt in DTYPE_BYTES}
        return d


def meta_transformer(config: dict, guidance_channels: int = 0) -> nn.Module:
    """``CogVideoXTransformer3DModel(**config)`` on the meta device, widened by ``guidance_channels``."""
    from diffusers import CogVideoXTransformer3DModel

    from gsdit.dit.widen import widen_patch_embed

    with torch.device("meta"):
        model = CogVideoXTransformer3DModel(**config)
        if guidance_channels:
            widen_patch_embed(model, extra_channels=guidance_channels)
    return model


def meta_vae(config: dict) -> nn.Module:
    """``AutoencoderKLCogVideoX(**config)`` on the meta device."""
    from diffusers import AutoencoderKLCogVideoX

    with torch.device("meta"):
        return AutoencoderKLCogVideoX(**config)


def meta_text_encoder(config: dict) -> nn.Module:
    """``T5EncoderModel`` of a T5 ``config.json`` dict on the meta device (the encoder stack only)."""
    from transformers import T5Config, T5EncoderModel

    with torch.device("meta"):
        return T5EncoderModel(T5Config.from_dict(dict(config))).eval()


def count_module(module: nn.Module, name: str = "") -> ComponentCount:
    """Count a module's parameters (shared ones once), floating buffers, nn.Linear weights, and the
    parameters of its ``_keep_in_fp32_modules`` (matched on a dotted name's parts, as transformers does).

    Works alike on the meta device and on a real one (only shapes are read).
    """
    params = sum(p.numel() for p in module.parameters())
    buffers = sum(b.numel() for b in module.buffers() if b.is_floating_point())
    seen: set[int] = set()
    linear = 0
    for m in module.modules():
        if isinstance(m, nn.Linear) and id(m.weight) not in seen:
            seen.add(id(m.weight))
            linear += m.weight.numel()
    keep = set(getattr(module, "_keep_in_fp32_modules", None) or ())
    kept = sum(p.numel() for n, p in module.named_parameters() if keep & set(n.split(".")))
    largest, largest_n = "", 0
    for mod_name, m in module.named_modules():
        n = sum(p.numel() for p in m.parameters(recurse=False))
        if n > largest_n:
            largest, largest_n = mod_name, n
    return ComponentCount(name, params, buffers, linear, kept, largest, largest_n)


def model_configs(model: str | ModelConfigs, what: str = "model") -> ModelConfigs:
    """The :class:`ModelConfigs` of ``model`` (a key of ``MODELS``, case-insensitive, or configs)."""
    if isinstance(model, ModelConfigs):
        return model
    key = str(model).lower()
    if key not in MODELS:
        raise InputError(f"{what} must be one of {', '.join(MODELS)}, got {model!r}")
    return MODELS[key]


def component_counts(model: str | ModelConfigs) -> dict[str, ComponentCount]:
    """Counts of a base's components, built on the meta device.

    Keys: ``transformer`` (the base), ``transformer_gsdit`` (widened by 16 guidance channels), ``vae`` (with
    its ``vae_encoder`` and ``vae_decoder`` halves), ``text_encoder`` (T5-XXL encoder).
    """
    cfg = model_configs(model)
    base = meta_transformer(cfg.transformer)
    wide = meta_transformer(cfg.transformer, GUIDANCE_CHANNELS)
    vae = meta_vae(cfg.vae)
    te = meta_text_encoder(cfg.text_encoder)
    return {
        "transformer": count_module(base, "transformer"),
        "transformer_gsdit": count_module(wide, "transformer_gsdit"),
        "vae": count_module(vae, "vae"),
        "vae_encoder": count_module(vae.encoder, "vae_encoder"),
        "vae_decoder": count_module(vae.decoder, "vae_decoder"),
        "text_encoder": count_module(te, "text_encoder"),
    }
