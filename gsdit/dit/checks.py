"""Up-front checks of GS-DiT's inputs, cheap to import (no torch / diffusers at import time).

Every entry point (``gsdit generate``, ``gsdit dit pairs``, training) calls these before heavy work and before
anything is written:

* :func:`check_frames` / :func:`check_size` — what the causal VAE and the patch embedding accept: 8k+1 frames
  (an odd latent count that decodes back to the same frames), height and width positive multiples of 16
  (×8 VAE, ×2 patches);
* :func:`check_device` — a device string torch understands and that exists here;
* :func:`resolve_dit_source` — a local checkpoint folder, or a hub id decided without waiting on the network;
* :func:`check_generate_options` — all of ``gsdit generate``'s model options at once.
"""

from __future__ import annotations

import functools
import math
import numbers
import os
import re
import socket
import threading
from pathlib import Path
from typing import Any
from urllib.parse import urlparse

from gsdit.errors import InputError
from gsdit.utils.devices import check_device

__all__ = [
    "check_frames",
    "check_size",
    "check_device",
    "check_sampling",
    "looks_like_path",
    "resolve_dit_source",
    "check_generate_options",
    "native_shape",
]

_HUB_ID = re.compile(r"[A-Za-z0-9][\w.-]*/[A-Za-z0-9][\w.-]*")
_CONNECT_TIMEOUT_S = 2.0


def check_frames(num_frames: int, what: str = "num_frames") -> int:
    """``num_frames`` if it is 8k+1 (1, 9, 17, …, 49), else an :class:`InputError` naming ``what``."""
    integral = isinstance(num_frames, numbers.Integral) and not isinstance(num_frames, bool)
    if not integral or num_frames < 1 or (num_frames - 1) % 8:
        near = max(9, 8 * round((int(num_frames) - 1) / 8) + 1) if integral else 49
        raise InputError(f"{what} must be 8k+1 frames (9, 17, ..., 49), got {num_frames!r}: try {near}")
    return num_frames


def check_size(height: int, width: int, what: str = "height/width") -> tuple[int, int]:
    """(height, width) if both are positive multiples of 16, else an :class:`InputError` naming ``what``."""
    for v in (height, width):
        if isinstance(v, bool) or not isinstance(v, numbers.Integral) or v < 16 or v % 16:
            raise InputError(f"{what} must be positive multiples of 16 (at least 16), got {height}x{width}")
    return height, width


def looks_like_path(source: str) -> bool:
    """True when ``source`` reads as a filesystem path rather than a hub id ``owner/name``."""
    s = str(source)
    if s.startswith(("/", ".", "~")) or s.count("/") > 1 or "\\" in s or os.sep != "/" and os.sep in s:
        return True
    if "/" not in s:
        return True  # a bare name: a folder here (hub ids of CogVideoX / GS-DiT are owner/name)
    return Path(s.split("/", 1)[0]).exists() or not _HUB_ID.fullmatch(s)


@functools.lru_cache(maxsize=4)
def _hub_reachable(endpoint: str) -> bool:
    """Can a TCP connection to the hub be opened within a couple of seconds (DNS included)?"""
    url = urlparse(endpoint)
    host, port = url.hostname, url.port or (443 if url.scheme == "https" else 80)
    if not host:
        return False
    ok = []

    def probe() -> None:
        try:
            with socket.create_connection((host, port), timeout=_CONNECT_TIMEOUT_S):
                ok.append(True)
        except OSError:
            pass

    t = threading.Thread(target=probe, daemon=True)
    t.start()
    t.join(_CONNECT_TIMEOUT_S + 0.5)  # getaddrinfo has no timeout of its own
    return bool(ok)


def _hub_offline() -> bool:
    if os.environ.get("HF_HUB_OFFLINE", "").strip().lower() in ("1", "true", "yes", "on"):
        return True
    return not _hub_reachable(os.environ.get("HF_ENDPOINT", "https://huggingface.co"))


def resolve_dit_source(source: str | os.PathLike, what: str = "--dit") -> str:
    """Where to load a GS-DiT checkpoint / CogVideoX base from, decided here and at once.

    An existing path is returned as it is (it must be a directory). A string that reads as a path
    (:func:`looks_like_path`) and does not exist is refused. A hub id ``owner/name`` is returned as it is when
    the hub answers; offline (``HF_HUB_OFFLINE=1`` or no connection within ~2 s) it resolves to its copy in
    the local hub cache, or is refused in one line — instead of a minute of retries.
    """
    s = str(source)
    p = Path(s).expanduser()
    if p.exists():
        if not p.is_dir():
            raise InputError(f"{what} {s} is a file; expected a GS-DiT checkpoint folder or a hub id")
        return str(p)
    if looks_like_path(s):
        raise InputError(
            f"{what} {s} does not exist (expected a GS-DiT checkpoint folder or a hub id owner/name)"
        )
    if not _hub_offline():
        return s
    try:
        from huggingface_hub import snapshot_download

        return snapshot_download(s, local_files_only=True)
    except Exception:  # noqa: BLE001 - any miss of the local cache means the same thing here
        raise InputError(
            f"{what} {s}: the hub is offline (HF_HUB_OFFLINE or no connection) and {s} is not in the local "
            f"hub cache; download it where there is network, or pass a local checkpoint folder"
        ) from None


def check_sampling(
    steps: int | None, guidance_scale: float | None, names=("--steps", "--guidance-scale"), allow_none=False
) -> None:
    """Denoising steps a positive integer, the CFG weight a finite number >= 0 (``names`` name them);
    ``allow_none``: either may be None (not given: the checkpoint's recommendation or a default)."""
    bad_steps = isinstance(steps, bool) or not isinstance(steps, numbers.Integral) or steps < 1
    if bad_steps and not (allow_none and steps is None):
        raise InputError(f"{names[0]} must be a positive number of denoising steps, got {steps!r}")
    if allow_none and guidance_scale is None:
        return
    ok = isinstance(guidance_scale, numbers.Real) and not isinstance(guidance_scale, bool)
    if not ok or not math.isfinite(guidance_scale) or guidance_scale < 0:
        raise InputError(f"{names[1]} must be a finite number >= 0, got {guidance_scale!r}")


def check_generate_options(steps: int | None, guidance_scale: float | None, device, dit) -> str:
    """All model options of ``gsdit generate`` before any rendering; returns the resolved ``dit`` source.
    ``None`` steps or guidance scale: the checkpoint's recommendation, checked when it is read."""
    check_sampling(steps, guidance_scale, allow_none=True)
    check_device(device)
    return resolve_dit_source(dit)


def native_shape(transformer_config: dict[str, Any], vae_scale: int = 8) -> tuple[int, int, int]:
    """(frames, height, width) in pixels a transformer was built for: ``sample_frames`` and the latent
    ``sample_height`` / ``sample_width`` × the VAE's spatial factor."""
    try:
        c = transformer_config
        return (
            int(c["sample_frames"]),
            int(c["sample_height"]) * vae_scale,
            int(c["sample_width"]) * vae_scale,
        )
    except (KeyError, TypeError, ValueError) as e:
        raise InputError(
            f"the DiT's transformer config has no usable sample sizes ({e}): pass --size, --frames"
        ) from None
