"""Render a pseudo 4D Gaussian field along a camera trajectory: the guidance video of GS-DiT."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numba
import numpy as np

from gsdit.errors import InputError
from gsdit.field.field import PseudoGaussianField
from gsdit.field.sizing import NORMALISE_FROM, RENDER_EPS2D, SIZINGS, adaptive_scales, grid_stretch
from gsdit.render import MAX_PIXELS, rasterize

__all__ = ["RenderedVideo", "render_field", "source_times", "rigid_transform"]


@dataclass
class RenderedVideo:
    rgb: np.ndarray  # [T, H, W, 3] float32 in [0, 1]
    alpha: np.ndarray  # [T, H, W] float32 coverage
    depth: np.ndarray  # [T, H, W] float32 camera z, 0 where uncovered

    def rgb_uint8(self) -> np.ndarray:  # [T, H, W, 3]
        return (np.clip(self.rgb, 0, 1) * 255 + 0.5).astype(np.uint8)

    def mask_uint8(self, threshold: float = 0.5) -> np.ndarray:  # [T, H, W] 0/255 coverage mask
        return np.where(self.alpha >= threshold, 255, 0).astype(np.uint8)


def source_times(trajectory, num_source_frames: int) -> np.ndarray:  # [T_out] float64
    """Source time of every output frame: the trajectory's ``time`` or the frame index."""
    n = len(trajectory)
    times = np.arange(n, dtype=np.float64) if trajectory.time is None else np.asarray(trajectory.time, float)
    if np.any(times < 0) or np.any(times > num_source_frames - 1):
        raise InputError(
            f"trajectory '{trajectory.name}' asks for source times outside 0..{num_source_frames - 1}"
        )
    return times


def rigid_transform(points: np.ndarray, T: np.ndarray) -> np.ndarray:  # noqa: N803
    """``R · p + t`` for points [N, 3] float32 and a 4×4 transform, accumulated in float64 and returned as
    float32 (a compiled loop: BLAS's float32 matrix product on an [N, 3] array is slower and its threads
    compete with the rasterizer's)."""
    T = np.asarray(T, np.float64)
    return _rigid(np.ascontiguousarray(points, np.float32), T[:3, :3].copy(), T[:3, 3].copy())


@numba.njit(cache=True)
def _rigid(p, R, t):  # noqa: N803
    out = np.empty_like(p)
    for i in range(p.shape[0]):
        x, y, z = np.float64(p[i, 0]), np.float64(p[i, 1]), np.float64(p[i, 2])
        for k in range(3):
            out[i, k] = R[k, 0] * x + R[k, 1] * y + R[k, 2] * z + t[k]
    return out


def normalise_coverage(rgb: np.ndarray, alpha: np.ndarray, background: np.ndarray) -> np.ndarray:
    """Colour divided by coverage where α ≥ ``NORMALISE_FROM``, fading linearly to ``background`` below:
    ``c̄ · k + background · (1 − k)`` with c̄ = (rgb − (1 − α)·background) / α and k = min(1, α / 0.5)."""
    # c̄·k = fg / max(α, 0.5) for every α (k = 1 above 0.5, α/0.5 below), so one division does it
    a0 = np.float32(NORMALISE_FROM)
    d = np.maximum(alpha, a0)[..., None]
    if not np.any(background):
        out = rgb / d
    else:
        a = alpha[..., None]
        out = (rgb - (1.0 - a) * background) / d + background * np.maximum(0.0, 1.0 - a / a0)
    return np.clip(out, 0.0, 1.0, out=out).astype(np.float32, copy=False)


def render_field(
    field: PseudoGaussianField,
    trajectory,  # gsdit.camera.Trajectory
    src_c2w: np.ndarray | None = None,  # [T, 4, 4] the clip's poses (global trajectories need them)
    width: int | None = None,
    height: int | None = None,
    background: np.ndarray | None = None,  # [3]
    backend: str = "auto",
    on_frame: Callable[[int], None] | None = None,
    sizing: str = "adaptive",
) -> RenderedVideo:
    """Render frame i of the trajectory from the field at source time ``time[i]`` (default i).

    The camera of frame i, expressed in source-camera coordinates of that time, is M_i =
    ``trajectory.camera_from_source(src_c2w)[i]``; a Gaussian at p (source camera t) is drawn at
    M_i⁻¹ p. Intrinsics are the trajectory's per-frame K, or the field's. ``on_frame(i)`` is called
    after each frame (progress bars). Fractional source times interpolate (:meth:`PseudoGaussianField.frame`).

    ``sizing="adaptive"`` (default) sizes every Gaussian for the output camera (:mod:`gsdit.field.sizing`)
    and divides the colour by the coverage α where α ≥ 0.5 (fading linearly to the background below), so
    a magnified surface keeps its brightness between Gaussians; ``"fixed"`` draws ``field.scales`` and
    returns the plain composite (the renderer before adaptive sizing).
    """
    if sizing not in SIZINGS:
        raise InputError(f"sizing must be one of {', '.join(SIZINGS)}, got {sizing!r}")
    H, W = field.image_size
    H, W = height or H, width or W
    if H * W > MAX_PIXELS:  # before the [T, H, W, 3] outputs are allocated
        raise InputError(f"render size {W}x{H} exceeds the rasterizer's limit of {MAX_PIXELS} pixels")
    times = source_times(trajectory, field.num_frames)
    cams = trajectory.camera_from_source(src_c2w)  # [T_out, 4, 4]
    Ks = trajectory.intrinsics(field.K)  # [T_out, 3, 3]
    if (H, W) != field.image_size and trajectory.K is None:
        Ks = Ks.copy()
        Ks[:, 0] *= W / field.image_size[1]
        Ks[:, 1] *= H / field.image_size[0]
    n = len(trajectory)
    rgb = np.zeros((n, H, W, 3), np.float32)
    alpha = np.zeros((n, H, W), np.float32)
    depth = np.zeros((n, H, W), np.float32)
    bg = np.zeros(3, np.float32) if background is None else np.asarray(background, np.float32).reshape(3)
    for i in range(n):
        g = field.frame(int(np.floor(times[i])), time=times[i])
        w2c = np.linalg.inv(cams[i])
        source_view = np.array_equal(w2c, np.eye(4))
        if source_view:  # the source camera (the viewer's look-through, checks)
            means = g.means
        else:
            means = rigid_transform(g.means, w2c)
        kw = {}
        if sizing == "adaptive":
            f_out = 0.5 * (Ks[i][0, 0] + Ks[i][1, 1])
            stretch = None
            if not (source_view and np.allclose(Ks[i], field.K)):  # the source view: 1 px apart by design
                stretch = grid_stretch(
                    means, Ks[i], g.footprint, g.index, field.num_gaussians, field.image_size
                )
            scales = adaptive_scales(g.footprint, means[:, 2], f_out, stretch=stretch)
            kw["eps2d"] = RENDER_EPS2D
        else:
            scales = g.scales
        out = rasterize(
            means, g.colors, g.opacities, scales, Ks[i], W, H, background=bg, backend=backend, **kw
        )
        rgb[i], alpha[i], depth[i] = out.rgb, out.alpha, out.depth
        if sizing == "adaptive":
            rgb[i] = normalise_coverage(rgb[i], alpha[i], bg)
        if on_frame is not None:
            on_frame(i)
    return RenderedVideo(rgb=rgb, alpha=alpha, depth=depth)
