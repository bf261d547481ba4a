"""The pseudo 4D Gaussian field: one Gaussian per source pixel, positioned in every frame's camera.

GS-DiT §3.2 builds the guidance of its video model from a "pseudo 4D Gaussian field": Gaussians whose
3D centres follow the scene through time (from dense 3D tracks, or from per-frame depth lifting), with a
constant scale and opacity and the colour of their source pixel. Rendering the field from a new camera
gives a video with the right geometry but with holes and stretching artefacts, which GS-DiT repairs.

Layout (the arrays of the DESIGN.md ``field.npz``): T frames, N Gaussians,

    positions  [T, N, 3] float32   centre of Gaussian n in camera-t coordinates (OpenCV axes)
    colors     [N, 3] or [T, N, 3] float32 in [0, 1]
    scales     [N] or [N, 3]       float32 standard deviations in metres (> 0), constant over time
    opacities  [N]                 float32 in (0, 1]
    K          [3, 3]              intrinsics of the source camera
    image_size (H, W)              source resolution
    source     "depth" | "tracks"  how the positions were obtained
    alive      [T, N] bool         optional: Gaussians that exist at time t (valid depth, kept tracks)
    reference  [N] int32           optional (track fields): the frame whose pixel Gaussian n is; several
                                   values make a multi-reference field (:mod:`gsdit.field.multi`)
    footprint  [N] float32         optional (track fields): the world size in metres of one source pixel of
                                   Gaussian n in its reference frame (depth / focal length there)

Depth fields need neither: Gaussian n is pixel n of frame t at every t, and its footprint at time t is
z_t / f. The footprint is what the renderer's ``sizing="adaptive"`` (:mod:`gsdit.field.sizing`) needs to
size every Gaussian for the camera it is drawn in; ``scales`` are the fixed sizes of ``sizing="fixed"``.

Files: :func:`save_field` writes the compact ``field.npz`` of :mod:`gsdit.field.storage` by default
(``format="gsdit-field"``, version 2; about a fifth of the layout above): only alive entries are stored,
so positions (and [T,N,3] colours) of entries that are not alive read back as 0; alive positions come back
within 1/64 px of reprojection through K and 0.05 % of depth, everything else exactly (uint8-derived
colours included). ``save_field(..., compact=False)`` writes the arrays above as they are (float32);
:func:`load_field` reads both.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, replace

import numpy as np

from gsdit.errors import InputError
from gsdit.field import storage
from gsdit.io.atomic import atomic_path
from gsdit.io.npz import read_npz

__all__ = ["PseudoGaussianField", "FrameGaussians", "save_field", "load_field"]

LEGACY_SCALE_PX = 0.6  # the builders' fixed scale (source px) before footprints were stored


@dataclass
class FrameGaussians:
    """The Gaussians alive at one time step, in source-camera coordinates of that time."""

    means: np.ndarray  # [M, 3] float32
    colors: np.ndarray  # [M, 3] float32
    opacities: np.ndarray  # [M] float32
    scales: np.ndarray  # [M] or [M, 3] float32
    footprint: np.ndarray | None = None  # [M] float32 metres per source pixel at the Gaussian's reference
    index: np.ndarray | None = None  # [M] int64 which Gaussians of the field these are (None: all, in order)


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
    reference: np.ndarray | None = None  # [N] int32 frame index
    footprint: np.ndarray | None = None  # [N] float32 metres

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
        if self.reference is not None:
            ref = np.asarray(self.reference)
            if ref.shape != (N,) or not np.issubdtype(ref.dtype, np.integer):
                raise InputError(f"field reference must be [{N}] integers, got {ref.dtype} {ref.shape}")
            if ref.size and (ref.min() < 0 or ref.max() >= T):
                raise InputError(f"field reference frames must lie in 0..{T - 1}")
            object.__setattr__(self, "reference", ref.astype(np.int32))
        if self.footprint is not None:
            object.__setattr__(self, "footprint", np.asarray(self.footprint, dtype=np.float32))
            if self.footprint.shape != (N,):
                raise InputError(f"field footprint must be [{N}], got {self.footprint.shape}")
        self._check_values()

    def _check_values(self) -> None:
        """Finite positions, colours in [0, 1], finite scales > 0, opacities in (0, 1], a usable K."""
        for name in ("positions", "colors", "scales", "opacities", "footprint"):
            a = getattr(self, name)
            if a is None:
                continue
            if not np.all(np.isfinite(a)):
                raise InputError(f"field {name} hold non-finite values ({np.count_nonzero(~np.isfinite(a))})")
        if self.colors.size and (self.colors.min() < 0 or self.colors.max() > 1):
            raise InputError("field colors must lie in [0, 1]")
        if self.scales.size and self.scales.min() <= 0:
            raise InputError("field scales must be > 0")
        if self.footprint is not None and self.footprint.size and self.footprint.min() <= 0:
            raise InputError("field footprint must be > 0")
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

    @property
    def focal(self) -> float:
        """The mean focal length of the source camera (px)."""
        return float(0.5 * (self.K[0, 0] + self.K[1, 1]))

    @property
    def references(self) -> list[int]:
        """The reference frames of a track field (one for a single-reference field); [] for depth fields."""
        return [] if self.reference is None else sorted({int(r) for r in np.unique(self.reference)})

    def frame(self, t: int, time: float | None = None) -> FrameGaussians:
        """The Gaussians alive at frame ``t``; ``time`` (fractional source time) interpolates.

        Track fields: Gaussian n is the same surface point at every time, so its position is interpolated
        linearly between the two frames around ``time`` where it is alive in both; alive in one of them
        only (a track that ends, a change of owner in a multi-reference field), it is drawn at that
        frame's position while that frame is the nearer one. Depth fields: pixel n
        of frame t0 and of frame t1 = t0 + 1 is blended (position and colour) where its two depths agree
        within 5 % (the same surface, moving), and taken from the nearer frame in time where they do not
        (a depth edge passing through the pixel: blending would leave a point floating between the two
        surfaces); a pixel alive in only one of the two frames comes from that one. Slow motion therefore
        moves on every output frame instead of holding frames.
        """
        T = self.num_frames
        if not 0 <= t < T:
            raise InputError(f"frame {t} outside the field's 0..{T - 1}")
        if time is None or T == 1 or float(time) == int(np.floor(time)):
            if time is not None:
                t = int(np.clip(np.floor(time), 0, T - 1))
            return self._select(self.positions[t], self.colors_at(t), self._alive(t))
        time = float(np.clip(time, 0, T - 1))
        t0 = int(np.floor(time))
        t1 = min(t0 + 1, T - 1)
        a = np.float32(time - t0)
        if self.source == "tracks":
            if self.alive is None:
                pos = (1 - a) * self.positions[t0] + a * self.positions[t1]
                return self._select(pos, self.colors_at(t0), None)
            al0, al1 = self.alive[t0], self.alive[t1]
            # both frames: interpolate; one frame only (a track that ends, or a Gaussian whose owner
            # changes in a multi-reference field): that frame's position while it is the nearer one
            w = np.where(al0 & al1, a, np.where(al0, 0.0, 1.0)).astype(np.float32)[:, None]
            keep = (al0 & al1) | (al0 & (a < 0.5)) | (al1 & (a >= 0.5))
            pos = (1 - w) * self.positions[t0] + w * self.positions[t1]
            return self._select(pos, self.colors_at(t0), keep)
        p0, p1 = self.positions[t0], self.positions[t1]
        al0, al1 = self._alive(t0), self._alive(t1)
        al0 = np.ones(len(p0), bool) if al0 is None else al0
        al1 = np.ones(len(p1), bool) if al1 is None else al1
        z0, z1 = p0[:, 2], p1[:, 2]
        same = al0 & al1 & (np.abs(z1 - z0) <= 0.05 * np.maximum(np.minimum(z0, z1), 1e-6))
        near0 = a < 0.5
        use0 = ~same & (al0 & (near0 | ~al1))  # not blended: frame t0's pixel where it is nearer or alone
        w = np.where(same, a, np.where(use0, 0.0, 1.0)).astype(np.float32)[:, None]
        pos = (1 - w) * p0 + w * p1
        colors = (1 - w) * self.colors_at(t0) + w * self.colors_at(t1)
        return self._select(pos, colors, al0 | al1)

    def _alive(self, t: int) -> np.ndarray | None:
        return None if self.alive is None else self.alive[t]

    def footprints(self, positions: np.ndarray) -> np.ndarray:  # [N] float32
        """Metres per source pixel of every Gaussian: its stored footprint (track fields); for a depth
        field its depth in ``positions`` (the frame's own) over the focal length; for a track field
        written before footprints were stored, its scale over the builders' former 0.6 px."""
        if self.footprint is not None:
            return self.footprint
        if self.source == "depth":
            return np.maximum(positions[:, 2], 1e-6).astype(np.float32) / np.float32(self.focal)
        return (self.scales if self.scales.ndim == 1 else self.scales.mean(-1)) / np.float32(LEGACY_SCALE_PX)

    def _select(self, pos, colors, keep) -> FrameGaussians:
        foot = self.footprints(pos)
        if keep is None or keep.all():
            return FrameGaussians(pos, colors, self.opacities, self.scales, foot)
        idx = np.flatnonzero(keep)
        return FrameGaussians(
            pos[idx], colors[idx], self.opacities[idx], self.scales[idx], foot[idx], idx.astype(np.int64)
        )

    def with_positions(self, positions: np.ndarray) -> PseudoGaussianField:
        return replace(self, positions=positions)


def save_field(
    field: PseudoGaussianField, path: str | os.PathLike, compress: bool = False, compact: bool = True
) -> None:
    """Write ``field.npz`` atomically: by default the compact file of :mod:`gsdit.field.storage`
    (``format="gsdit-field"``, version 2: only alive entries, positions as a projection through K; 41 MB
    instead of 202 MB for 49 frames of 320×512). Positions, and [T,N,3] colours, of entries that are not
    alive are not stored and load back as 0; alive positions come back within 1/64 px of reprojection and
    0.05 % of depth, uint8 colours exactly. ``compact=False`` writes the DESIGN.md arrays (float32, exact)
    for tools that read those; :func:`load_field` reads both. ``compress`` zips the arrays (slower)."""
    if compact:
        arrays = storage.encode_field(field)
    else:
        arrays = dict(
            positions=field.positions,
            colors=field.colors,
            scales=field.scales,
            opacities=field.opacities,
            K=field.K,
            image_size=np.asarray(field.image_size, dtype=np.int64),
            source=np.asarray(field.source),
        )
        for key in ("alive", "reference", "footprint"):
            if getattr(field, key) is not None:
                arrays[key] = getattr(field, key)
    with atomic_path(path) as tmp:
        (np.savez_compressed if compress else np.savez)(tmp, **arrays)


def _image_size(a: np.ndarray, path) -> tuple[int, int]:
    if a.shape != (2,) or not np.issubdtype(a.dtype, np.integer):
        raise InputError(f"{path}: field image_size must be two integers (H, W), got {a.dtype} {a.shape}")
    return int(a[0]), int(a[1])


def load_field(path: str | os.PathLike) -> PseudoGaussianField:
    """Read ``field.npz``, compact (:mod:`gsdit.field.storage`) or in the DESIGN.md layout (no pickles);
    a missing key, a wrong shape, a non-finite value or a corrupt compact file raises :class:`InputError`
    naming the file."""
    z = read_npz(path, set(), "field.npz")
    try:
        if storage.is_compact(z):
            return PseudoGaussianField(**storage.decode_field(z, path))
        missing = {"positions", "colors", "scales", "opacities", "K", "image_size", "source"} - set(z)
        if missing:
            raise InputError(f"{path}: not a field.npz file (missing {', '.join(sorted(missing))})")
        return PseudoGaussianField(
            positions=z["positions"],
            colors=z["colors"],
            scales=z["scales"],
            opacities=z["opacities"],
            K=z["K"],
            image_size=_image_size(z["image_size"], path),
            source=str(z["source"]),
            alive=z.get("alive"),
            reference=z.get("reference"),
            footprint=z.get("footprint"),
        )
    except InputError as e:
        raise InputError(e if str(e).startswith(f"{path}: ") else f"{path}: {e}") from None
    except (TypeError, ValueError) as e:  # e.g. arrays of strings
        raise InputError(f"{path}: not a field.npz file ({e})") from None
