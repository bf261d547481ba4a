"""Keeping the covered pixels of the guidance: GS-DiT's output pasted back onto the render outside the holes.

GS-DiT regenerates every pixel, the covered ones too. A model whose VAE or transformer loses detail (the
small CPU-trained ones of ``weights/``) makes covered regions worse than the render it was given. With
``--keep-covered`` the output is the render where the field covers the pixel and GS-DiT's video in the
holes, joined softly:

    w = box₃(erode₁(covered)),    out = w · guidance + (1 − w) · generated

``covered`` is the coverage mask of the render (alpha ≥ 0.5: ``mask.mp4`` of ``gsdit render``), eroded by
``feather`` pixels (the render's hole borders are half-transparent and dark, so they come from GS-DiT) and
blurred by a (2·feather + 1)² box, per frame. The paper's GS-DiT does not do this; it is an option of ours,
off by default, and the repair evaluation reports both (``GS-DiT`` and ``GS-DiT, covered kept``).
"""

from __future__ import annotations

import numpy as np

from gsdit.errors import InputError

__all__ = ["keep_covered", "covered_weight"]


def covered_weight(covered: np.ndarray, feather: int = 1) -> np.ndarray:
    """float32 ``[T, H, W]`` in [0, 1]: 1 deep inside covered regions, 0 in holes (module docstring)."""
    from scipy import ndimage

    covered = np.asarray(covered, dtype=bool)
    if covered.ndim != 3:
        raise InputError(f"covered must be [T, H, W], got shape {covered.shape}")
    if int(feather) != feather or feather < 0:
        raise InputError(f"feather must be an integer >= 0, got {feather!r}")
    if feather == 0:
        return covered.astype(np.float32)
    size = 2 * int(feather) + 1
    inner = ndimage.binary_erosion(covered, structure=np.ones((1, size, size), bool), border_value=1)
    return ndimage.uniform_filter(inner.astype(np.float32), size=(1, size, size), mode="nearest")


def keep_covered(
    generated: np.ndarray,  # uint8 [T, H, W, 3]
    guidance: np.ndarray,  # uint8 [T, H, W, 3]
    covered: np.ndarray,  # bool [T, H, W] (or a 0/255 mask video [T, H, W] / [T, H, W, 3])
    feather: int = 1,
) -> np.ndarray:  # uint8 [T, H, W, 3]
    """The guidance where it is covered, ``generated`` in the holes, feathered (module docstring)."""
    generated, guidance = np.asarray(generated), np.asarray(guidance)
    if generated.shape != guidance.shape or generated.ndim != 4 or generated.shape[-1] != 3:
        raise InputError(
            f"generated {generated.shape} and guidance {guidance.shape} must both be [T, H, W, 3]"
        )
    covered = np.asarray(covered)
    if covered.ndim == 4:  # a mask video read back as RGB
        covered = covered[..., 0]
    if covered.dtype != bool:
        covered = covered >= 128
    if covered.shape != generated.shape[:3]:
        raise InputError(f"coverage mask {covered.shape} must match the video {generated.shape[:3]}")
    w = covered_weight(covered, feather)[..., None]
    out = w * guidance.astype(np.float32) + (1.0 - w) * generated.astype(np.float32)
    return np.clip(np.rint(out), 0, 255).astype(np.uint8)
