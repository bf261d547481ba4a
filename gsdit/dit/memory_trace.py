"""Peak memory of a computation traced on the meta device: bytes of the tensors it creates, while they live.

Running a model on ``torch.device("meta")`` computes every shape and dtype and allocates nothing, so a
full-size CogVideoX forward pass, backward pass or VAE decode can be replayed on a CPU in a second or two.
:class:`LiveBytes` is a ``TorchDispatchMode`` that sees every aten op of such a run: each new storage an op
returns is counted (``UntypedStorage.nbytes()``) until its last reference dies (a ``weakref.finalize`` on
the storage, whose Python object PyTorch keeps as long as the storage exists, also when only autograd or a
checkpoint holds it). ``peak`` is then the largest total of live bytes the run reached — what
``torch.cuda.max_memory_allocated`` would add on top of what was resident before, for the same sequence
of ops, assuming the allocator packs perfectly.

What a trace does not see: storages that existed before it (parameters, inputs: the caller adds them),
scratch memory kernels allocate internally (cuDNN / cuBLAS workspaces), the caching allocator's rounding
and fragmentation, and the CUDA context. And the op sequence on the meta device is not always the CUDA
one: ``scaled_dot_product_attention`` falls back to its math form (an S×S score matrix) off CUDA, where
CUDA runs a fused flash kernel; :func:`fused_attention` replaces it, for the trace, by a stand-in that
allocates exactly what the flash kernel allocates (output, log-sum-exp; and in backward dq, dk, dv with
the fp32 dq accumulator).
"""

from __future__ import annotations

import contextlib
import weakref

import torch
import torch.nn.functional as F
from torch.utils._python_dispatch import TorchDispatchMode
from torch.utils._pytree import tree_leaves

__all__ = ["LiveBytes", "fused_attention"]


class LiveBytes(TorchDispatchMode):
    """Live and peak bytes of the storages created by the ops run inside the context.

    ``cur``: bytes alive now; ``peak``: the maximum of ``cur`` since entry or the last :meth:`reset_peak`;
    ``extra``: bytes the caller accounts by hand (:meth:`add`), counted in ``cur`` and ``peak`` alike.
    """

    def __init__(self) -> None:
        super().__init__()
        self.cur = 0
        self.peak = 0
        self._live: dict[int, int] = {}  # StorageImpl address -> bytes

    def add(self, nbytes: int) -> None:
        """Account ``nbytes`` (positive or negative) that no traced op allocates, e.g. fp32 gradients."""
        self.cur += nbytes
        self.peak = max(self.peak, self.cur)

    def reset_peak(self) -> None:
        """Restart the peak at the bytes alive now (to measure one phase of a run)."""
        self.peak = self.cur

    def _free(self, key: int) -> None:
        self.cur -= self._live.pop(key, 0)

    def __torch_dispatch__(self, func, types, args=(), kwargs=None):
        out = func(*args, **(kwargs or {}))
        inputs = {
            t.untyped_storage()._cdata for t in tree_leaves((args, kwargs)) if isinstance(t, torch.Tensor)
        }
        for t in tree_leaves(out):
            if not isinstance(t, torch.Tensor):
                continue
            storage = t.untyped_storage()
            key = storage._cdata
            if key in inputs or key in self._live:  # a view, an in-place result, or already counted
                continue
            nbytes = storage.nbytes()
            self._live[key] = nbytes
            weakref.finalize(storage, self._free, key)
            self.add(nbytes)
        return out


class _FlashAttention(torch.autograd.Function):
    """Allocation pattern of a flash-attention kernel over [B, H, S, d] tensors, with no arithmetic."""

    @staticmethod
    def forward(ctx, q, k, v):
        lse = q.new_empty(q.shape[:-1], dtype=torch.float32)  # [B, H, S] log-sum-exp, kept for backward
        out = q.new_empty((*q.shape[:-1], v.shape[-1]))
        ctx.save_for_backward(q, k, v, out, lse)
        return out

    @staticmethod
    def backward(ctx, grad_out):
        q, k, v, _out, lse = ctx.saved_tensors
        delta = torch.empty_like(lse)  # rowsum(dO ∘ O), fp32
        dq_accum = torch.empty_like(q, dtype=torch.float32)
        dq, dk, dv = torch.empty_like(q), torch.empty_like(k), torch.empty_like(v)
        del delta, dq_accum
        return dq, dk, dv


def _fused_sdpa(query, key, value, attn_mask=None, dropout_p=0.0, is_causal=False, scale=None, **_):
    if attn_mask is not None or dropout_p:  # flash does not take these: keep PyTorch's own path
        return _REAL_SDPA(query, key, value, attn_mask, dropout_p, is_causal, scale=scale)
    return _FlashAttention.apply(query, key, value)


_REAL_SDPA = F.scaled_dot_product_attention


@contextlib.contextmanager
def fused_attention():
    """Within the block, ``F.scaled_dot_product_attention`` without a mask allocates like a flash kernel.

    Only for traces on the meta device: the stand-in computes nothing (its outputs are uninitialised).
    """
    F.scaled_dot_product_attention = _fused_sdpa
    try:
        yield
    finally:
        F.scaled_dot_product_attention = _REAL_SDPA
