"""Render a pseudo 4D Gaussian field along a camera trajectory: the guidance video of GS-DiT."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from gsdit.errors import InputError
from gsdit.field.field import PseudoGaussianField
from gsdit.render import MAX_PIXELS, rasterize

__all__ = ["RenderedVideo", "render_field", "source_times"]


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


def render_field(
    field: PseudoGaussianField,
    trajectory,  # gsdit.camera.Trajectory
    src_c2w: np.ndarray | None = None,  # [T, 4, 4] the clip's poses (global trajectories need them)
    width: int | None = None,
    height: int | None = None,
    background: np.ndarray | None = None,  # [3]
    backend: str = "auto",
    on_frame: Callable[[int], None] | None = None,
) -> RenderedVideo:
    """Render frame i of the trajectory from the field at source time ``time[i]`` (default i).

    The camera of frame i, expressed in source-camera coordinates of that time, is M_i =
    ``trajectory.camera_from_source(src_c2w)[i]``; a Gaussian at p (source camera t) is drawn at
    M_i⁻¹ p. Intrinsics are the trajectory's per-frame K, or the field's. ``on_frame(i)`` is called
    after each frame (progress bars).
    """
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
    for i in range(n):
        t = int(round(times[i]))
        g = field.frame(t, time=times[i])
        w2c = np.linalg.inv(cams[i])
        means = (g.means.astype(np.float64) @ w2c[:3, :3].T + w2c[:3, 3]).astype(np.float32)
        out = rasterize(
            means, g.colors, g.opacities, g.scales, Ks[i], W, H, background=background, backend=backend
        )
        rgb[i], alpha[i], depth[i] = out.rgb, out.alpha, out.depth
        if on_frame is not None:
            on_frame(i)
    return RenderedVideo(rgb=rgb, alpha=alpha, depth=depth)
