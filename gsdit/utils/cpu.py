"""What this CPU does fast."""

from __future__ import annotations

import torch

__all__ = ["cpu_bf16_fast"]


def cpu_bf16_fast() -> bool:
    """Whether this CPU runs oneDNN's bfloat16 kernels natively (AVX-512 BF16 or AMX). Elsewhere (AVX2 only)
    bfloat16 autocast is emulated: measured ~50× slower per VAE step on a 2-core AMD EPYC."""
    try:
        return bool(torch.ops.mkldnn._is_mkldnn_bf16_supported())
    except (AttributeError, RuntimeError):
        return False
