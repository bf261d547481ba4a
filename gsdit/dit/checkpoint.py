"""The GS-DiT checkpoint format: a diffusers directory that describes itself.

A GS-DiT checkpoint is a diffusers pipeline directory plus one small JSON file::

    DIR/
      gsdit.json            {"format": "gsdit-dit", "version": 1, "base_in_channels": 16,
                             "guidance_channels": 16, "guidance_encoding": "single", "guidance_stride": 4,
                             "base_model": "THUDM/CogVideoX-2b"}
      model_index.json      _class_name "GSDiTPipeline"; components as in CogVideoXPipeline
      transformer/          CogVideoXTransformer3DModel, config in_channels = 32, safetensors weights
      vae/ text_encoder/ tokenizer/ scheduler/

Every component loads with its library's own ``from_pretrained`` (the transformer with diffusers'
``CogVideoXTransformer3DModel.from_pretrained(DIR, subfolder="transformer")``). A *transformer-only*
checkpoint has ``gsdit.json`` and ``transformer/`` but no ``model_index.json``; the other components then come
from ``base_model``. ``gsdit.json`` is what marks a GS-DiT checkpoint: the channel count alone cannot tell
(CogVideoX-5b-I2V already takes 32 channels).
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass
from pathlib import Path

from gsdit.dit.widen import install_guidance_projection, widen_patch_embed
from gsdit.errors import InputError

__all__ = ["META_FILE", "GSDiTMeta", "read_meta", "write_meta", "load_gsdit_transformer", "dtype_kwargs"]

META_FILE = "gsdit.json"
_FORMAT = "gsdit-dit"
_VERSION = 1


@dataclass
class GSDiTMeta:
    """What ``gsdit.json`` records about a GS-DiT checkpoint."""

    base_in_channels: int  # input channels of the base transformer (the noisy latents' C)
    guidance_channels: int  # extra input channels taken by the guidance latents
    guidance_encoding: str = "single"  # how each guidance frame is VAE-encoded (gsdit.dit.guidance)
    guidance_stride: int = 4  # guidance frames are 0, stride, 2·stride, … of the output video
    base_model: str | None = None  # where the base CogVideoX came from (hub id or path), for provenance
    # per-channel latent mean and std (gsdit.dit.latent_norm); None: the scalar scaling only
    latent_mean: list[float] | None = None
    latent_std: list[float] | None = None
    # the sampler settings the model card recommends; None: the command's own default
    sampling_steps: int | None = None
    sampling_guidance_scale: float | None = None

    def to_json(self) -> str:
        return json.dumps({"format": _FORMAT, "version": _VERSION, **dataclasses.asdict(self)}, indent=2)


def read_meta(path: str | Path) -> GSDiTMeta | None:
    """``gsdit.json`` of a checkpoint directory, None if ``path`` is no local GS-DiT checkpoint."""
    f = Path(path) / META_FILE
    if not f.is_file():
        return None
    try:
        d = json.loads(f.read_text())
    except json.JSONDecodeError as e:
        raise InputError(f"{f}: not valid JSON ({e})") from None
    if d.pop("format", None) != _FORMAT or d.pop("version", None) != _VERSION:
        raise InputError(f"{f}: not a {_FORMAT} v{_VERSION} file")
    names = {fl.name for fl in dataclasses.fields(GSDiTMeta)}
    unknown = sorted(set(d) - names)
    if unknown:
        raise InputError(f"{f}: unknown keys {unknown}")
    try:
        meta = GSDiTMeta(**d)
    except TypeError as e:
        raise InputError(f"{f}: {e}") from None
    if meta.sampling_steps is not None or meta.sampling_guidance_scale is not None:
        from gsdit.dit.checks import check_sampling

        check_sampling(
            meta.sampling_steps,
            meta.sampling_guidance_scale,
            names=(f"{f}: sampling_steps", f"{f}: sampling_guidance_scale"),
            allow_none=True,
        )
    if meta.latent_mean is not None or meta.latent_std is not None:
        from gsdit.dit.latent_norm import check_channel_norm

        check_channel_norm(meta.latent_mean, meta.latent_std, str(f))
        if len(meta.latent_mean) != meta.guidance_channels:
            raise InputError(
                f"{f}: latent_mean has {len(meta.latent_mean)} channels, "
                f"the guidance {meta.guidance_channels}"
            )
    return meta


def write_meta(path: str | Path, meta: GSDiTMeta) -> None:
    (Path(path) / META_FILE).write_text(meta.to_json() + "\n")


def dtype_kwargs(dtype) -> dict:
    """``{"dtype": dtype}`` for ``from_pretrained`` where diffusers renamed ``torch_dtype``, else the old."""
    if dtype is None:
        return {}
    try:
        from diffusers.utils.deprecation_utils import _resolve_dtype  # noqa: F401  (present once renamed)
    except ImportError:
        return {"torch_dtype": dtype}
    return {"dtype": dtype}


def load_gsdit_transformer(path: str | Path, dtype=None, extra_channels: int | None = None):
    """Load a GS-DiT transformer, or a CogVideoX base transformer and widen it. Returns (transformer, meta).

    ``path`` is a GS-DiT checkpoint (``gsdit.json`` beside ``transformer/``), a base pipeline directory or
    hub id (``transformer/`` subfolder), or a bare transformer directory (``config.json``). A base is widened
    by ``extra_channels`` (default: its ``out_channels``, the VAE latent channels).
    """
    from diffusers import CogVideoXTransformer3DModel

    p = Path(path)
    meta = read_meta(p)
    if meta is not None:
        tr = CogVideoXTransformer3DModel.from_pretrained(p, subfolder="transformer", **dtype_kwargs(dtype))
        want = meta.base_in_channels + meta.guidance_channels
        if tr.config.in_channels != want:
            raise InputError(f"{p}: transformer in_channels={tr.config.in_channels}, gsdit.json says {want}")
        return install_guidance_projection(tr, meta.base_in_channels), meta
    if (p / "config.json").is_file() and not (p / "transformer").is_dir():
        tr = CogVideoXTransformer3DModel.from_pretrained(p, **dtype_kwargs(dtype))
    else:
        tr = CogVideoXTransformer3DModel.from_pretrained(
            str(path), subfolder="transformer", **dtype_kwargs(dtype)
        )
    extra = extra_channels or tr.config.out_channels
    base_in = tr.config.in_channels
    widen_patch_embed(tr, extra_channels=extra)
    return tr, GSDiTMeta(base_in_channels=base_in, guidance_channels=extra, base_model=str(path))
