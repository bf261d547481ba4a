"""D3D-PT weight files: ``NAME.safetensors`` (float32 tensors) beside ``NAME.json`` (the network config).

Loading is strict: every key of the network must be in the file with the same shape, the file may hold
no other key, every tensor must be finite and every config value valid (:class:`D3DPTConfig`); a
mismatch raises :class:`InputError` naming the file and the first offending key. Only
safetensors are read (no pickle), so untrusted weight files cannot run code.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import torch

from gsdit.errors import InputError
from gsdit.io.atomic import atomic_path
from gsdit.tracking.model import D3DPT, D3DPTConfig

__all__ = ["save_weights", "load_weights", "weight_paths"]

FORMAT = "gsdit-d3dpt"


def weight_paths(path: str | os.PathLike) -> tuple[Path, Path]:
    """(tensors, config) of a weight name given as ``NAME``, ``NAME.safetensors`` or ``NAME.json``."""
    p = Path(path)
    if p.is_dir():
        return p / "model.safetensors", p / "config.json"
    if p.suffix in (".safetensors", ".json"):
        p = p.with_suffix("")
    return p.with_suffix(".safetensors"), p.with_suffix(".json")


def save_weights(model: D3DPT, path: str | os.PathLike, meta: dict | None = None) -> tuple[Path, Path]:
    from safetensors.torch import save_file

    st, js = weight_paths(path)
    st.parent.mkdir(parents=True, exist_ok=True)
    tensors = {k: v.detach().to("cpu", torch.float32).contiguous() for k, v in model.state_dict().items()}
    with atomic_path(st) as tmp:
        save_file(tensors, str(tmp), metadata={"format": FORMAT})
    doc = {"format": FORMAT, "version": 1, "config": model.cfg.to_dict(), "meta": meta or {}}
    with atomic_path(js) as tmp:
        Path(tmp).write_text(json.dumps(doc, indent=2) + "\n")
    return st, js


def load_weights(path: str | os.PathLike, device: str | torch.device = "cpu") -> D3DPT:
    """A :class:`D3DPT` in eval mode with the weights of ``path`` (strict keys and shapes)."""
    from safetensors import SafetensorError
    from safetensors.torch import load_file

    st, js = weight_paths(path)
    for f in (st, js):
        if not f.is_file():
            raise InputError(f"D3D-PT weights not found: {f}")
    try:
        doc = json.loads(js.read_text())
    except (OSError, json.JSONDecodeError) as e:
        raise InputError(f"{js}: not a readable JSON config ({e})") from None
    if not isinstance(doc, dict) or doc.get("format") != FORMAT or not isinstance(doc.get("config"), dict):
        raise InputError(f"{js}: not a {FORMAT} config (needs format={FORMAT!r} and a 'config' object)")
    try:
        cfg = D3DPTConfig.from_dict(doc["config"])
    except (TypeError, ValueError) as e:
        raise InputError(f"{js}: bad config: {e}") from None
    try:
        tensors = load_file(str(st))
    except (SafetensorError, OSError) as e:
        raise InputError(f"{st}: not a readable safetensors file ({e})") from None
    model = D3DPT(cfg)
    expected = model.state_dict()
    missing = sorted(set(expected) - set(tensors))
    extra = sorted(set(tensors) - set(expected))
    if missing or extra:
        parts = []
        if missing:
            parts.append(f"missing {', '.join(missing[:3])}{' ...' if len(missing) > 3 else ''}")
        if extra:
            parts.append(f"unexpected {', '.join(extra[:3])}{' ...' if len(extra) > 3 else ''}")
        raise InputError(f"{st}: weights do not match the {cfg.variant} network: {'; '.join(parts)}")
    for k, v in expected.items():
        if tuple(tensors[k].shape) != tuple(v.shape):
            raise InputError(
                f"{st}: {k} has shape {tuple(tensors[k].shape)}, the network needs {tuple(v.shape)}"
            )
    bad = next(
        (k for k, v in tensors.items() if v.is_floating_point() and not bool(v.isfinite().all())), None
    )
    if bad is not None:
        raise InputError(f"{st}: tensor {bad} holds non-finite values (NaN or inf); the weights are corrupt")
    model.load_state_dict(tensors, strict=True)
    return model.to(device).eval()
