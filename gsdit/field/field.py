"""The pseudo 4D Gaussian field: one Gaussian per source pixel, positioned in every frame's camera.

GS-DiT §3.2 builds the guidance of its video model from a "pseudo 4D Gaussian field": Gaussians whose
3D centres follow the scene through time (from dense 3D tracks, or from per-frame depth lifting), with a
constant scale and opacity and the colour of their source pixel. Rendering the field from a new camera
gives a video with the right geometry but with holes and stretching artefacts, which GS-DiT repairs.

Layout (and the ``field.npz`` file format of DESIGN.md): T frames, N Gaussians,

    positions  [T, N, 3] float32   centre of Gaussian n in camera-t coordinates (OpenCV axes)
    colors     [N, 3] or [T, N, 3] float32 in [0, 1]
    scales     [N] or [N, 3]       float32 standard deviations in metres (> 0), constant over time
    opacities  [N]                 float32 in (0, 1]
    K          [3, 3]              intrinsics of the source camera
    image_size (H, W)              source resolution
    source     "depth" | "tracks"  how the positions were obtained
    alive      [T, N] bool         optional: Gaussians that exist at time t (valid depth, kept tracks)
"""

from __future__ import annotations

import os
from dataclasses import dataclass, replace

import numpy as np

from gsdit.errors import InputError
from gsdit.io.atomic import atomic_path
from gsdit.io.npz import read_npz

__all__ = ["PseudoGaussianField", "FrameGaussians", "save_field", "load_field"]


@dataclass
class FrameGaussians:
    """The Gaussians alive at one time step, in source-camera coordinates of that time."""

    means: np.ndarray  # [M, 3] float32
    colors: np.ndarray  # [M, 3] float32
    opacities: np.ndarray  # [M] float32
    scales: np.ndarray  # [M] or [M, 3] float32


@dataclass(frozen=True)
class PseudoGaussianField:
    """Gaussians of every source time (DESIGN.md, field.npz); frozen: :meth:`with_` makes a checked copy."""

    positions: np.ndarray  # [T, N, 3]
    colors: np.ndarray  # [N, 3] or [T, N, 3]
    scales: np.ndarray  # [N] or [N, 3]
    opacities: np.ndarray  # [N]
    K: np.ndarray  # [3, 3]
    image_size: tuple[int, int]  # (H, W)
    source: str = "depth"
    alive: np.ndarray | None = None  # [T, N] bool

    def __post_init__(self) -> None:
        object.__setattr__(self, "positions", np.asarray(self.positions, dtype=np.float32))
        object.__setattr__(self, "colors", np.asarray(self.colors, dtype=np.float32))
        object.__setattr__(self, "scales", np.asarray(self.scales, dtype=np.float32))
        object.__setattr__(self, "opacities", np.asarray(self.opacities, dtype=np.float32))
        object.__setattr__(self, "K", np.asarray(self.K, dtype=np.float64))
        object.__setattr__(self, "image_size", (int(self.image_size[0]), int(self.image_size[1])))
        if self.positions.ndim != 3 or self.positions.shape[-1] != 3:
            raise InputError(f"field positions must be [T,N,3], got {self.positions.shape}")
        T, N = self.positions.shape[:2]
        if self.colors.shape not in ((N, 3), (T, N, 3)):
            raise InputError(f"field colors must be [{N},3] or [{T},{N},3], got {self.colors.shape}")
        if self.scales.shape not in ((N,), (N, 3)):
            raise InputError(f"field scales must be [{N}] or [{N},3], got {self.scales.shape}")
        if self.opacities.shape != (N,):
            raise InputError(f"field opacities must be [{N}], got {self.opacities.shape}")
        if self.K.shape != (3, 3):
            raise InputError(f"field K must be 3x3, got {self.K.shape}")
        if self.source not in ("depth", "tracks"):
            raise InputError(f"field source must be 'depth' or 'tracks', got {self.source!r}")
        if self.alive is not None:
            object.__setattr__(self, "alive", np.asarray(self.alive, dtype=bool))
            if self.alive.shape != (T, N):
                raise InputError(f"field alive must be [{T},{N}], got {self.alive.shape}")
        self._check_values()

    def _check_values(self) -> None:
        """Finite positions, colours in [0, 1], finite scales > 0, opacities in (0, 1], a usable K."""
        for name in ("positions", "colors", "scales", "opacities"):
            a = getattr(self, name)
            if not np.all(np.isfinite(a)):
                raise InputError(f"field {name} hold non-finite values ({np.count_nonzero(~np.isfinite(a))})")
        if self.colors.size and (self.colors.min() < 0 or self.colors.max() > 1):
            raise InputError("field colors must lie in [0, 1]")
        if self.scales.size and self.scales.min() <= 0:
            raise InputError("field scales must be > 0")
        if self.opacities.size and (self.opacities.min() <= 0 or self.opacities.max() > 1):
            raise InputError("field opacities must lie in (0, 1]")
        if not np.all(np.isfinite(self.K)) or not (self.K[0, 0] > 0 and self.K[1, 1] > 0):
            raise InputError("field K must be finite with positive focal lengths")
        if min(self.image_size) < 1:
            raise InputError(f"field image_size must be positive, got {self.image_size}")

    def with_(self, **changes) -> PseudoGaussianField:
        """A checked copy with some fields replaced (``field.with_(positions=p)``)."""
        return replace(self, **changes)

    @property
    def num_frames(self) -> int:
        return int(self.positions.shape[0])

    @property
    def num_gaussians(self) -> int:
        return int(self.positions.shape[1])

    def colors_at(self, t: int) -> np.ndarray:  # [N, 3]
        return self.colors if self.colors.ndim == 2 else self.colors[t]

    def frame(self, t: int, time: float | None = None) -> FrameGaussians:
        """The Gaussians alive at frame ``t``; ``time`` (fractional source time) interpolates positions.

        Interpolation between frames is meaningful only for track fields, where Gaussian n is the same
        surface point at every time; depth fields use the nearest frame.
        """
        T = self.num_frames
        if not 0 <= t < T:
            raise InputError(f"frame {t} outside the field's 0..{T - 1}")
        pos = self.positions[t]
        keep = self.alive[t] if self.alive is not None else None
        if time is not None and self.source == "tracks" and T > 1:
            time = float(np.clip(time, 0, T - 1))
            t0 = int(np.floor(time))
            t1 = min(t0 + 1, T - 1)
            a = np.float32(time - t0)
            pos = (1 - a) * self.positions[t0] + a * self.positions[t1]
            if self.alive is not None:
                keep = self.alive[t0] & self.alive[t1]
        colors = self.colors_at(t)
        if keep is None:
            return FrameGaussians(pos, colors, self.opacities, self.scales)
        return FrameGaussians(pos[keep], colors[keep], self.opacities[keep], self.scales[keep])

    def with_positions(self, positions: np.ndarray) -> PseudoGaussianField:
        return replace(self, positions=positions)


def save_field(field: PseudoGaussianField, path: str | os.PathLike, compress: bool = False) -> None:
    """Write ``field.npz`` (DESIGN.md) atomically."""
    arrays = dict(
        positions=field.positions,
        colors=field.colors,
        scales=field.scales,
        opacities=field.opacities,
        K=field.K,
        image_size=np.asarray(field.image_size, dtype=np.int64),
        source=np.asarray(field.source),
    )
    if field.alive is not None:
        arrays["alive"] = field.alive
    with atomic_path(path) as tmp:
        (np.savez_compressed if compress else np.savez)(tmp, **arrays)


def _image_size(a: np.ndarray, path) -> tuple[int, int]:
    if a.shape != (2,) or not np.issubdtype(a.dtype, np.integer):
        raise InputError(f"{path}: field image_size must be two integers (H, W), got {a.dtype} {a.shape}")
    return int(a[0]), int(a[1])


def load_field(path: str | os.PathLike) -> PseudoGaussianField:
    """Read ``field.npz`` (no pickles); a missing key, a wrong shape or a non-finite value raises
    :class:`InputError` naming the file."""
    required = {"positions", "colors", "scales", "opacities", "K", "image_size", "source"}
    z = read_npz(path, required, "field.npz")
    try:
        return PseudoGaussianField(
            positions=z["positions"],
            colors=z["colors"],
            scales=z["scales"],
            opacities=z["opacities"],
            K=z["K"],
            image_size=_image_size(z["image_size"], path),
            source=str(z["source"]),
            alive=z.get("alive"),
        )
    except InputError as e:
        raise InputError(e if str(e).startswith(f"{path}: ") else f"{path}: {e}") from None
    except (TypeError, ValueError) as e:  # e.g. arrays of strings
        raise InputError(f"{path}: not a field.npz file ({e})") from None
