"""The torch device a user asks for, checked before any work (one check for every command); the CPU's name
for benchmark records."""

from __future__ import annotations

import platform
from pathlib import Path

from gsdit.errors import InputError

__all__ = ["check_device", "cpu_name"]


def check_device(device, flag: str = "--device"):
    """``torch.device(device)`` (None: CUDA if available, else CPU) after checking that it exists here."""
    import torch

    if device is None:
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    try:
        dev = torch.device(device)
    except (RuntimeError, TypeError, ValueError):
        raise InputError(f"{flag} {device!r} is not a torch device (cpu, cuda, cuda:1, mps)") from None
    if dev.type == "cuda":
        if not torch.cuda.is_available():
            raise InputError(f"{flag} {device!r}: CUDA is not available on this machine (use --device cpu)")
        if dev.index is not None and dev.index >= torch.cuda.device_count():
            raise InputError(f"{flag} {device!r}: only {torch.cuda.device_count()} CUDA device(s) here")
    elif dev.type == "mps" and not torch.backends.mps.is_available():
        raise InputError(f"{flag} {device!r}: MPS is not available on this machine")
    elif dev.type not in ("cpu", "cuda", "mps"):
        raise InputError(f"{flag} {device!r}: unsupported device type {dev.type!r} (cpu, cuda, mps)")
    return dev


def cpu_name() -> str:
    """The CPU's model name from /proc/cpuinfo (benchmark records), else the machine type."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.machine()
