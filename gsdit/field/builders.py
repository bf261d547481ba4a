"""Building pseudo 4D Gaussian fields: from per-frame depth, from dense tracks, from one posed frame.

Every builder places one Gaussian per source pixel, with the colour of that pixel and a constant
opacity. Its size is chosen when it is drawn (:mod:`gsdit.field.sizing`, ``sizing="adaptive"``, the
default) from its *footprint*, the world size of one source pixel where it was lifted:

    footprint_n = z_n / f        (f = the mean focal length of K, z_n its depth in its reference frame;
                                  depth fields: its depth in the current frame)

Track fields store it (``field.footprint``); depth fields derive it per frame from the positions. The
fixed isotropic scale ``scale_px · z_n / f`` (``field.scales``) is what ``sizing="fixed"`` draws:
``scale_px`` is the standard deviation in source pixels (default 0.6; depth fields take z_n per pixel as
its median depth over the clip, which is why fixed sizing leaves a lattice where a near object uncovers
a far background).
"""

from __future__ import annotations

import numpy as np

from gsdit.camera.intrinsics import pixel_grid, unproject
from gsdit.core.depth import valid_depth
from gsdit.core.tracks import Tracks
from gsdit.errors import InputError
from gsdit.field.field import PseudoGaussianField

__all__ = ["from_depth", "from_tracks", "from_reference_frame", "check_field_params", "DEFAULT_SCALE_PX"]

DEFAULT_SCALE_PX = 0.6


def _valid(depth: np.ndarray) -> np.ndarray:
    return valid_depth(depth)


def check_field_params(
    scale_px: float, opacity: float, names: tuple[str, str] = ("scale_px", "opacity")
) -> tuple[float, float]:
    """(scale_px, opacity) as floats when scale_px is finite and > 0 and opacity is in (0, 1].

    Every builder calls this first; a CLI calls it before any heavy work with its flags as ``names``
    (``("--scale-px", "--opacity")``). :class:`InputError` names the bad one otherwise.
    """
    try:
        s, o = float(scale_px), float(opacity)
    except (TypeError, ValueError):
        raise InputError(
            f"{names[0]} and {names[1]} must be numbers, got {scale_px!r}, {opacity!r}"
        ) from None
    if not (np.isfinite(s) and s > 0):
        raise InputError(f"{names[0]} must be a finite number > 0, got {scale_px}")
    if not (np.isfinite(o) and 0 < o <= 1):
        raise InputError(f"{names[1]} must be a number in (0, 1], got {opacity}")
    return s, o


def _check_K(K: np.ndarray, name: str = "K") -> np.ndarray:
    K = np.asarray(K, dtype=np.float64)
    if K.shape != (3, 3) or not np.all(np.isfinite(K)) or not (K[0, 0] > 0 and K[1, 1] > 0):
        raise InputError(f"{name} must be a finite 3x3 matrix with positive focal lengths")
    return K


def _check_frames(frames: np.ndarray, depth: np.ndarray | None) -> None:
    if frames.ndim != 4 or frames.shape[-1] != 3:
        raise InputError(f"frames must be [T,H,W,3], got {frames.shape}")
    if depth is None:
        return
    if depth.shape != frames.shape[:3]:
        raise InputError(f"depth has shape {depth.shape}, the frames are {frames.shape[:3]}")


def _colors(frames: np.ndarray) -> np.ndarray:
    if frames.dtype == np.uint8:
        return frames.astype(np.float32) / 255.0
    return np.clip(frames.astype(np.float32), 0.0, 1.0)


def _footprint(z: np.ndarray, K: np.ndarray) -> np.ndarray:
    """Metres per source pixel at depth z: z / f (f the mean focal length)."""
    return np.maximum(z, 1e-6).astype(np.float32) / np.float32(0.5 * (K[0, 0] + K[1, 1]))


def _scales(z: np.ndarray, K: np.ndarray, scale_px: float) -> np.ndarray:
    f = 0.5 * (K[0, 0] + K[1, 1])
    return (scale_px * z / f).astype(np.float32)


def from_depth(
    frames: np.ndarray,  # [T, H, W, 3] uint8 or float in [0, 1]
    depth: np.ndarray,  # [T, H, W] metres
    K: np.ndarray,  # [3, 3]
    scale_px: float = DEFAULT_SCALE_PX,
    opacity: float = 1.0,
) -> PseudoGaussianField:
    """Per-frame depth lifting: at time t, the Gaussians are frame t's pixels lifted with depth t.

    Gaussian n is pixel n at every time (its colour changes with the frame); pixels without depth are
    not alive. Its scale uses the pixel's median valid depth over time, so that it is constant.
    """
    scale_px, opacity = check_field_params(scale_px, opacity)
    frames = np.asarray(frames)
    depth = np.asarray(depth, dtype=np.float32)
    K = _check_K(K)
    _check_frames(frames, depth)
    T, H, W = depth.shape
    valid = _valid(depth)
    if not valid.any():
        raise InputError("depth has no valid (finite, positive) value")
    z = np.where(valid, depth, 0.0)
    positions = unproject(pixel_grid(H, W)[None], z, K).astype(np.float32).reshape(T, H * W, 3)
    ever = valid.any(axis=0)  # pixels with a depth in some frame (the others get the clip's median)
    z_med = np.full((H, W), np.median(depth[valid]), np.float64)
    z_med[ever] = np.nanmedian(np.where(valid[:, ever], depth[:, ever], np.nan), axis=0)
    z_med = z_med.reshape(-1)
    return PseudoGaussianField(
        positions=positions,
        colors=_colors(frames).reshape(T, H * W, 3),
        scales=_scales(z_med, K, scale_px),
        opacities=np.full(H * W, opacity, np.float32),
        K=K,
        image_size=(H, W),
        source="depth",
        alive=valid.reshape(T, H * W),
    )


def from_tracks(
    tracks: Tracks,
    frames: np.ndarray,  # [T, H, W, 3]: the query frame gives the colours
    K: np.ndarray | None = None,  # [3, 3]; default: the tracks' own K
    scale_px: float = DEFAULT_SCALE_PX,
    opacity: float = 1.0,
    keep_occluded: bool = True,
) -> PseudoGaussianField:
    """Track-based field: Gaussian n is query-frame pixel n, moved to its tracked 3D position at every t.

    Occluded track points are kept by default: they are hidden behind the occluder from the source
    camera, and a new camera that looks behind the occluder sees them (that is what tracks add over
    per-frame depth). ``keep_occluded=False`` renders only what the source camera saw at each time.
    Points with depth 0 (no measurement) are never alive; tracks whose ``xy`` or ``depth`` hold
    non-finite values, or negative depths, are refused (a corrupt ``tracks.npz``), as are tracks without
    a single point of positive depth (the field would render nothing).
    """
    scale_px, opacity = check_field_params(scale_px, opacity)
    frames = np.asarray(frames)
    _check_frames(frames, None)
    T, H, W = tracks.shape
    n_bad = int(np.count_nonzero(~np.isfinite(tracks.xy).all(-1)))
    if n_bad:
        raise InputError(f"tracks xy holds non-finite positions at {n_bad} points (a corrupt tracks.npz?)")
    n_bad = int(np.count_nonzero(~np.isfinite(tracks.depth) | (tracks.depth < 0)))
    if n_bad:
        raise InputError(
            f"tracks depth holds negative or non-finite values at {n_bad} points (a corrupt tracks.npz?)"
        )
    if not np.any(tracks.depth > 0):
        raise InputError("tracks depth has no positive value: the field would be empty")
    if frames.shape[:3] != (T, H, W) and frames.shape[1:3] != (H, W):
        raise InputError(f"tracks are {T}x{H}x{W}, the frames are {frames.shape[:3]}")
    q = tracks.query_frame
    if K is None:
        if tracks.K is None:
            raise InputError("tracks carry no intrinsics: pass K")
        Ks = tracks.K if tracks.K.ndim == 3 else np.broadcast_to(tracks.K, (T, 3, 3))
        for Kt in Ks:
            _check_K(Kt, "tracks K")
    else:
        Ks = np.broadcast_to(_check_K(K), (T, 3, 3))
    valid = _valid(tracks.depth) & np.all(np.isfinite(tracks.xy), axis=-1)
    if not keep_occluded:
        valid &= tracks.visible
    z = np.where(valid, tracks.depth, 0.0)
    xy = np.where(valid[..., None], tracks.xy, 0.0)
    positions = np.stack([unproject(xy[t], z[t], Ks[t]) for t in range(T)]).astype(np.float32)
    z_q = tracks.depth[q].reshape(-1)
    z_q = np.where(_valid(z_q), z_q, np.nanmedian(tracks.depth[valid]) if valid.any() else 1.0)
    return PseudoGaussianField(
        positions=positions.reshape(T, H * W, 3),
        colors=_colors(frames[q]).reshape(H * W, 3),
        scales=_scales(z_q, Ks[q], scale_px),
        opacities=np.full(H * W, opacity, np.float32),
        K=Ks[q],
        image_size=(H, W),
        source="tracks",
        alive=valid.reshape(T, H * W),
        reference=np.full(H * W, q, np.int32),
        footprint=_footprint(z_q, Ks[q]),
    )


def from_reference_frame(
    frames: np.ndarray,  # [T, H, W, 3]
    depth: np.ndarray,  # [T, H, W] (only the reference frame's depth is used)
    K: np.ndarray,  # [3, 3]
    c2w: np.ndarray | None = None,  # [T, 4, 4] camera-to-world; None = a static camera
    reference: int = 0,
    scale_px: float = DEFAULT_SCALE_PX,
    opacity: float = 1.0,
) -> PseudoGaussianField:
    """A static world: frame ``reference`` lifted once and expressed in every frame's camera.

    For a static scene seen by a moving posed camera (RGB-D recordings), rendering this field into the
    real camera of frame k is a novel-view synthesis of frame ``reference`` that frame k's image checks.
    The field is a track field (Gaussian n is the same world point at every time).
    """
    scale_px, opacity = check_field_params(scale_px, opacity)
    frames = np.asarray(frames)
    _check_frames(frames, None)
    K = _check_K(K)
    T, H, W = frames.shape[:3]
    if not 0 <= reference < T:
        raise InputError(f"reference frame {reference} outside 0..{T - 1}")
    d = np.asarray(depth[reference], dtype=np.float32)
    if d.shape != (H, W):
        raise InputError(f"depth frames are {d.shape}, the frames are {(H, W)}")
    valid = _valid(d).reshape(-1)
    if not valid.any():
        raise InputError(f"depth of reference frame {reference} has no valid value")
    X_ref = unproject(pixel_grid(H, W), np.where(_valid(d), d, 0.0), K).reshape(-1, 3)
    if c2w is None:
        rel = np.broadcast_to(np.eye(4), (T, 4, 4))
    else:
        c2w = np.asarray(c2w, dtype=np.float64)
        if c2w.shape != (T, 4, 4):
            raise InputError(f"c2w must be [{T},4,4], got {c2w.shape}")
        if not np.all(np.isfinite(c2w)) or np.any(np.abs(np.linalg.det(c2w[:, :3, :3])) < 1e-9):
            raise InputError("c2w must hold finite, invertible camera-to-world poses")
        rel = np.linalg.inv(c2w) @ c2w[reference]  # camera-ref → camera-t
    positions = np.einsum("tij,nj->tni", rel[:, :3, :3], X_ref) + rel[:, None, :3, 3]
    return PseudoGaussianField(
        positions=positions.astype(np.float32),
        colors=_colors(frames[reference]).reshape(H * W, 3),
        scales=_scales(np.where(valid, d.reshape(-1), 1.0), K, scale_px),
        opacities=np.full(H * W, opacity, np.float32),
        K=K,
        image_size=(H, W),
        source="tracks",
        alive=np.broadcast_to(valid, (T, H * W)).copy(),
        reference=np.full(H * W, reference, np.int32),
        footprint=_footprint(np.where(valid, d.reshape(-1), 1.0), K),
    )
