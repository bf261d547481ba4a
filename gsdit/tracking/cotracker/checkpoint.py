"""Loading a CoTracker3 checkpoint (``scaled_offline.pth`` / ``scaled_online.pth`` or .safetensors), strictly.

``.pth`` files are read with ``torch.load(weights_only=True)``: tensors only, never arbitrary objects.
"""

from __future__ import annotations

import logging
import os
import pickle
from dataclasses import replace
from pathlib import Path

import torch
from torch import Tensor

from gsdit.errors import InputError
from gsdit.tracking.cotracker.blocks import CoTracker3Config
from gsdit.tracking.cotracker.models import CoTracker3Offline, CoTracker3Online

__all__ = ["VARIANTS", "load_cotracker3"]

logger = logging.getLogger(__name__)

VARIANTS = ("offline", "online")


def _read_state(p: Path) -> dict[str, Tensor]:
    if p.suffix == ".safetensors":
        from safetensors import SafetensorError
        from safetensors.torch import load_file

        try:
            obj = load_file(str(p))
        except (SafetensorError, OSError) as e:
            raise InputError(f"{p}: not a readable safetensors file ({e})") from None
    else:
        try:
            obj = torch.load(p, map_location="cpu", weights_only=True)
        except (pickle.UnpicklingError, RuntimeError, EOFError, OSError, ValueError) as e:
            msg = " ".join(str(e).split())[:200]
            raise InputError(f"{p}: not a readable PyTorch checkpoint ({type(e).__name__}: {msg})") from None
    if isinstance(obj, dict) and isinstance(obj.get("model"), dict):
        obj = obj["model"]
    if not isinstance(obj, dict) or not obj or not all(isinstance(v, Tensor) for v in obj.values()):
        raise InputError(f"{p}: not a state dict (a mapping of names to tensors, or {{'model': state dict}})")
    return {(k[len("module.") :] if k.startswith("module.") else k): v for k, v in obj.items()}


def load_cotracker3(
    path: str | os.PathLike,
    device: str | torch.device | None = None,
    variant: str | None = None,
    config: CoTracker3Config | None = None,
) -> CoTracker3Offline | CoTracker3Online:
    """A CoTracker3 network in eval mode with the weights of ``path``, loaded strictly.

    ``path``: a ``.pth`` (a state dict or ``{"model": state dict}``, optionally with DDP's ``module.``
    prefix; read with ``weights_only=True``) or a ``.safetensors`` file. ``variant``: ``"offline"`` or
    ``"online"``; None: ``"online"`` when the file name contains "online", else ``"offline"``.
    ``config``: the network sizes; None: the released checkpoints' sizes, with ``window_len`` read from
    the file's time embedding. ``device``: default CUDA when available, else CPU.
    Every key of the network must be in the file with the same shape and the file may hold no other key;
    otherwise :class:`InputError` names the file and the first offending key.
    """
    p = Path(path)
    if not p.is_file():
        raise InputError(f"CoTracker3 weights not found: {p}")
    if variant is None:
        variant = "online" if "online" in p.name.lower() else "offline"
    if variant not in VARIANTS:
        raise InputError(f"CoTracker3 variant must be one of {', '.join(VARIANTS)}, got {variant!r}")
    state = _read_state(p)
    cls = CoTracker3Online if variant == "online" else CoTracker3Offline
    if config is None:
        config = cls.default_config()
        emb = state.get("time_emb")
        if emb is not None and emb.ndim == 3 and emb.shape[1] >= 2:
            config = replace(config, window_len=int(emb.shape[1]))
    model = cls(config)
    expected = model.state_dict()
    missing = [k for k in expected if k not in state]
    unexpected = [k for k in state if k not in expected]
    mismatched = [k for k in expected if k in state and tuple(state[k].shape) != tuple(expected[k].shape)]
    if missing or unexpected or mismatched:
        counts = f"{len(missing)} missing, {len(unexpected)} unexpected, {len(mismatched)} mismatched"
        # the first offending key in the network's order, then the file's extra keys
        k = next((k for k in expected if k in missing or k in mismatched), None)
        if k is None:
            first = f"unexpected key {unexpected[0]!r}"
        elif k not in state:
            first = f"missing key {k!r}"
        else:
            first = f"shape of {k!r} is {tuple(state[k].shape)}, expected {tuple(expected[k].shape)}"
        raise InputError(
            f"{p}: not a CoTracker3 {variant} checkpoint of this configuration: {first} ({counts})"
        )
    model.load_state_dict(state, strict=True)
    dev = torch.device(device or ("cuda" if torch.cuda.is_available() else "cpu"))
    logger.info("loaded CoTracker3 %s (window %d) from %s", variant, config.window_len, p)
    return model.to(dev).eval()
