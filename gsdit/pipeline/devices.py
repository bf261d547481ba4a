"""The ``--device`` of a command, checked before any work."""

from __future__ import annotations

from gsdit.errors import InputError

__all__ = ["check_device"]


def check_device(device: str | None, flag: str = "--device") -> None:
    """A known torch device that exists here (None: the command's default)."""
    if device is None:
        return
    import torch

    try:
        dev = torch.device(device)
    except (RuntimeError, ValueError):
        raise InputError(f"{flag} {device!r} is not a device (cpu, cuda, cuda:1, ...)") from None
    if dev.type == "cuda" and not torch.cuda.is_available():
        raise InputError(f"{flag} {device}: CUDA is not available here")
    if dev.type == "cuda" and dev.index is not None and dev.index >= torch.cuda.device_count():
        raise InputError(f"{flag} {device}: this machine has {torch.cuda.device_count()} CUDA device(s)")
