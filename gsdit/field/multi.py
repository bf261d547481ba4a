"""Multi-reference pseudo 4D fields: Gaussians from several reference frames, each surface drawn once.

A field built from one reference frame (frame 0's dense 3D tracks, or frame 0 lifted and carried by the
recorded poses) loses everything that frame does not see: content that enters later, the background a
moving object uncovers. A multi-reference field lifts several frames r₁ … r_R, carries each through
time by its own motion (its dense tracks forward and backward in time, or the camera poses of a static
scene), and fuses them.

**Ownership.** At time t the references are ranked by their distance in time |t − r| (ties: the earlier
frame; for a static posed scene by the distance between the cameras, :func:`pose_distance`: there the
viewpoint, not the time, decides which frame looks most alike). The nearest owns what it draws; each
further reference adds only what the ones before it do not draw. Two rules say what "draws" means:

- ``surface`` (the default): in camera t at time t, a Gaussian is dropped where a reference ranked before
  it already puts a Gaussian in the same pixel within ``DEPTH_AGREEMENT`` (10 %) of its depth — the same
  surface, drawn once. In front of or behind what is drawn there (an occluder only it holds, the
  background behind a moving object), or outside the frame (what a new camera may see), it stays.
  This uses only where the Gaussians are at time t, so a drifting track cannot take a surface away.
  (Where the kept Gaussian lands near the pixel's edge the pixel centre can fall just under half
  coverage: 22 of 768 pixels in the small posed test scene; variants that keep both there doubled the
  drawn surface on DAVIS camel and cost 1–3 dB over covered pixels.)
- ``visibility``: every reference knows which frames see its Gaussians (``seen_r[k, n]``: its tracks say
  point n is visible in frame k and land within 10 % of frame k's depth; for a posed scene, point n
  projects in front of frame k's depth within 10 %), and Gaussian n of reference r is drawn at t unless a
  reference ranked before r sees it:

      alive_fused[t, (r, n)] = alive_r[t, n]  and  not any(seen_r[r', n] for r' ranked before r at t)

  Exact with exact tracks (the nearer reference's own pixel is that point); with a long track that
  drifts, a nearer reference "sees" a point it does not hold and the point is lost (on DAVIS camel
  with the shipped D3D-PT the vacated silhouette of an edit filled 0.18 against 0.20 for frame 0 alone).

**Choosing references** (:func:`choose_references`): ``auto`` starts from frame 0 and adds, greedily, the
frame that the current set covers least (:func:`landing_coverage`: the share of the frame's pixels that a
drawn Gaussian lands in — a fast stand-in for rendering the field at every source camera) until every
frame is covered to ``AUTO_COVERAGE`` or ``AUTO_MAX`` references are used.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from gsdit.camera.intrinsics import project
from gsdit.camera.trajectory import Trajectory
from gsdit.core.depth import valid_depth
from gsdit.errors import InputError
from gsdit.field.field import PseudoGaussianField
from gsdit.field.render import render_field

__all__ = [
    "AUTO_COVERAGE",
    "AUTO_MAX",
    "ReferenceField",
    "fuse_references",
    "parse_references",
    "seen_by_poses",
    "seen_by_tracks",
    "source_coverage",
    "landing_coverage",
    "time_distance",
    "pose_distance",
    "choose_references",
]

AUTO_COVERAGE = 0.98  # auto stops once every frame's source camera is covered this much
AUTO_MAX = 8  # ... or once this many references are used
DEPTH_AGREEMENT = 0.1  # relative depth difference within which a frame "sees" a point


@dataclass(frozen=True)
class ReferenceField:
    """A single-reference track field and which frames see each of its Gaussians."""

    field: PseudoGaussianField  # reference = r for every Gaussian
    seen: np.ndarray | None = None  # [T, N] bool: frame k sees Gaussian n (the visibility rule needs it)

    @property
    def frame(self) -> int:
        return int(self.field.reference[0])


def parse_references(spec: str | int | Sequence[int] | None, num_frames: int) -> str | list[int] | None:
    """``auto`` → "auto"; ``N`` → N frames spread evenly from 0 to the last; ``i,j,k`` → those frames.

    None means no multi-reference field; ``1`` is frame 0 alone, ``i,`` frame i alone; ``0`` (and any N < 1
    or N > T) is refused. Duplicates are dropped, order is kept; frames outside 0..T-1 are refused.
    """
    if spec is None:
        return None
    if isinstance(spec, str):
        s = spec.strip().lower()
        if s == "auto":
            return "auto"
        if "," in s:
            try:
                frames = [int(p) for p in s.split(",") if p.strip()]
            except ValueError:
                raise InputError(f"--references must be auto, N or frames i,j,k, got {spec!r}") from None
        else:
            try:
                n = int(s)
            except ValueError:
                raise InputError(f"--references must be auto, N or frames i,j,k, got {spec!r}") from None
            return _evenly(n, num_frames)
    elif isinstance(spec, int | np.integer):
        return _evenly(int(spec), num_frames)
    else:
        frames = [int(f) for f in spec]
    if not frames:
        raise InputError("--references lists no frame")
    bad = [f for f in frames if not 0 <= f < num_frames]
    if bad:
        raise InputError(f"--references frame {bad[0]} outside the clip's 0..{num_frames - 1}")
    return list(dict.fromkeys(frames))


def _evenly(n: int, num_frames: int) -> list[int]:
    if n < 1:
        raise InputError(f"--references N must be at least 1, got {n}")
    if n > num_frames:
        raise InputError(f"--references {n} exceeds the clip's {num_frames} frames")
    return sorted({int(round(x)) for x in np.linspace(0, num_frames - 1, n)})


def seen_by_tracks(
    visible: np.ndarray,  # [T, H, W] the tracks' visibility
    xy: np.ndarray,  # [T, H, W, 2]
    depth: np.ndarray,  # [T, H, W] the tracks' depth
    depth_maps: np.ndarray | None = None,  # [T, H, W] the clip's depth
    tolerance: float = DEPTH_AGREEMENT,
) -> np.ndarray:  # [T, N] bool
    """Frame k sees track n when the tracks say visible, inside the frame, with a depth > 0 — and, with
    ``depth_maps``, within ``tolerance`` of frame k's own depth where it lands: a track the tracker
    wrongly calls visible behind an occluder is then not "seen" (frame k's pixel there is the occluder),
    so it cannot take the place of a surface frame k does not hold."""
    T, H, W = visible.shape
    xy = xy.reshape(T, -1, 2)
    z = depth.reshape(T, -1)
    inside = (xy[..., 0] >= 0) & (xy[..., 0] < W) & (xy[..., 1] >= 0) & (xy[..., 1] < H)
    seen = visible.reshape(T, -1) & inside & valid_depth(z)
    if depth_maps is None:
        return seen
    for k in range(T):
        ok = seen[k]
        j = np.where(ok, xy[k, :, 0], 0).astype(np.int64)
        i = np.where(ok, xy[k, :, 1], 0).astype(np.int64)
        d = depth_maps[k][i, j]
        seen[k] = ok & valid_depth(d) & (np.abs(z[k] - d) <= tolerance * np.maximum(d, 1e-6))
    return seen


def seen_by_poses(
    field: PseudoGaussianField,
    depth: np.ndarray,  # [T, H, W] metres (completed where possible)
    tolerance: float = DEPTH_AGREEMENT,
) -> np.ndarray:  # [T, N] bool
    """Frame k sees a point of a static posed field when the point, in camera k, lands inside the image
    in front of a valid depth and within ``tolerance`` (relative) of it."""
    T, N = field.num_frames, field.num_gaussians
    seen = np.zeros((T, N), bool)
    for k in range(T):
        z = field.positions[k][:, 2]
        ok, i, j = _landing(field.positions[k], field.K, field.image_size)
        d = depth[k][i, j]
        ok &= valid_depth(d) & (np.abs(z - d) <= tolerance * np.maximum(d, 1e-6))
        if field.alive is not None:
            ok &= field.alive[k]
        seen[k] = ok
    return seen


def time_distance(t: int, r: int) -> float:
    """The default ranking of references at time t: their distance in time."""
    return float(abs(t - r))


def pose_distance(c2w: np.ndarray, metres_per_radian: float = 1.0) -> Callable[[int, int], float]:
    """A ranking for static posed scenes: how far camera r is from camera t, in metres of translation plus
    ``metres_per_radian`` per radian of rotation (the viewpoint, not the time, decides what looks alike)."""
    c2w = np.asarray(c2w, np.float64)

    def distance(t: int, r: int) -> float:
        dt = np.linalg.norm(c2w[t, :3, 3] - c2w[r, :3, 3])
        cos = (np.trace(c2w[t, :3, :3].T @ c2w[r, :3, :3]) - 1.0) / 2.0
        return float(dt + metres_per_radian * np.arccos(np.clip(cos, -1.0, 1.0)))

    return distance


def _landing(p: np.ndarray, K: np.ndarray, image_size) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Where camera-space points land: (inside the image and in front, row, column), 0 where not."""
    H, W = image_size
    xy, ok = project(p, K)
    u, v = xy[:, 0], xy[:, 1]
    ok &= np.isfinite(u) & np.isfinite(v) & (u >= 0) & (u < W) & (v >= 0) & (v < H)
    return ok, np.where(ok, v, 0).astype(np.int64), np.where(ok, u, 0).astype(np.int64)


def _rank(t: int, refs: list[int], distance: Callable[[int, int], float] = time_distance) -> list[int]:
    """Indices into ``refs``, nearest to t first (ties: the earlier frame)."""
    return sorted(range(len(refs)), key=lambda i: (distance(t, refs[i]), refs[i]))


RULES = ("surface", "visibility")


def _surface_owners(parts: Sequence[ReferenceField], refs: list[int], distance, alive: list[np.ndarray]):
    """The ``surface`` rule, in place on ``alive``: at time t, in camera t, references in rank order; a
    Gaussian is dropped where a reference ranked before it already draws the same pixel within
    ``DEPTH_AGREEMENT`` of its depth (the same surface). Behind or in front of what is drawn there (an
    occluded background, an occluder), or outside the frame, it stays."""
    first = parts[0].field
    H, W = first.image_size
    K = first.K
    T = first.num_frames
    for t in range(T):
        front = np.full(H * W, np.inf, np.float32)  # depth of the nearest kept Gaussian per pixel
        for i in _rank(t, refs, distance):
            a = alive[i][t]
            ids = np.flatnonzero(a)
            p = parts[i].field.positions[t, ids]
            z = p[:, 2]
            ok, row, col = _landing(p, K, (H, W))
            pix = row * W + col
            zf = front[pix]
            dup = ok & np.isfinite(zf) & (np.abs(z - zf) <= DEPTH_AGREEMENT * zf)
            a[ids[dup]] = False
            keep = ok & ~dup
            np.minimum.at(front, pix[keep], z[keep])


def fuse_references(
    parts: Sequence[ReferenceField],
    distance: Callable[[int, int], float] = time_distance,
    rule: str = "surface",
) -> PseudoGaussianField:
    """One field from several references under the ownership rule of the module docstring; ``distance(t,
    r)`` ranks the references at time t (default: |t − r|; :func:`pose_distance` for posed scenes).

    ``rule="surface"`` (default) decides at time t in camera t: a reference's Gaussian is dropped where
    one ranked before it already draws that pixel at the same depth. ``rule="visibility"`` decides from
    ``seen`` (the tracks' visibility in each reference frame); it is exact with exact tracks, but a long
    track that drifts makes a nearer reference "see" a point it does not hold, and the point is lost."""
    if rule not in RULES:
        raise InputError(f"fuse_references rule must be one of {', '.join(RULES)}, got {rule!r}")
    if not parts:
        raise InputError("fuse_references needs at least one reference")
    first = parts[0].field
    T = first.num_frames
    for p in parts:
        f = p.field
        if f.source != "tracks" or f.reference is None or f.footprint is None:
            raise InputError("fuse_references takes single-reference track fields (reference, footprint)")
        if f.num_frames != T or f.image_size != first.image_size or f.colors.ndim != 2:
            raise InputError("fuse_references: references must share frames, image size and [N,3] colours")
        if p.seen is None:
            if rule == "visibility":
                raise InputError("fuse_references: the visibility rule needs every reference's seen")
        elif p.seen.shape != (T, f.num_gaussians):
            raise InputError(f"fuse_references: seen must be [{T},{f.num_gaussians}], got {p.seen.shape}")
    if len(parts) == 1:
        return first
    refs = [p.frame for p in parts]
    if len(set(refs)) != len(refs):
        raise InputError(f"fuse_references: reference frames repeat ({refs})")
    alive = [
        np.ones((T, p.field.num_gaussians), bool) if p.field.alive is None else p.field.alive.copy()
        for p in parts
    ]
    if rule == "surface":
        _surface_owners(parts, refs, distance, alive)
    else:
        for i, p in enumerate(parts):
            for t in range(T):
                order = _rank(t, refs, distance)
                for j in order[: order.index(i)]:  # the references ranked before this one at time t
                    alive[i][t] &= ~p.seen[refs[j]]
    cat = np.concatenate
    return PseudoGaussianField(
        positions=cat([p.field.positions for p in parts], axis=1),
        colors=cat([p.field.colors for p in parts]),
        scales=cat([p.field.scales for p in parts]),
        opacities=cat([p.field.opacities for p in parts]),
        K=first.K,
        image_size=first.image_size,
        source="tracks",
        alive=cat(alive, axis=1),
        reference=cat([p.field.reference for p in parts]),
        footprint=cat([p.field.footprint for p in parts]),
    )


def landing_coverage(field: PseudoGaussianField) -> np.ndarray:  # [T]
    """A fast estimate of :func:`source_coverage` for choosing references: the fraction of frame k's
    pixels that an alive Gaussian lands in (its projection at time k, the pixel and its 4-neighbours)."""
    T = field.num_frames
    H, W = field.image_size
    K = field.K
    cov = np.zeros(T)
    for k in range(T):
        p = field.positions[k] if field.alive is None else field.positions[k][field.alive[k]]
        ok, row, col = _landing(p, K, (H, W))
        hit = np.zeros((H + 2, W + 2), bool)
        i, j = row[ok] + 1, col[ok] + 1
        for di, dj in ((0, 0), (1, 0), (-1, 0), (0, 1), (0, -1)):
            hit[i + di, j + dj] = True
        cov[k] = hit[1:-1, 1:-1].mean()
    return cov


def source_coverage(field: PseudoGaussianField, frames: Sequence[int] | None = None) -> np.ndarray:
    """Coverage (fraction of pixels with α ≥ 0.5) of the field rendered at each source frame's own camera
    and time; ``frames`` default: all."""
    ks = list(range(field.num_frames)) if frames is None else [int(k) for k in frames]
    eye = np.broadcast_to(np.eye(4), (len(ks), 4, 4)).copy()
    out = render_field(field, Trajectory(eye, None, np.asarray(ks, float), "relative", "source"))
    return (out.alpha >= 0.5).mean(axis=(1, 2))


def choose_references(
    build: Callable[[int], ReferenceField],
    num_frames: int,
    coverage: float = AUTO_COVERAGE,
    max_refs: int = AUTO_MAX,
    on_step: Callable[[list[int], np.ndarray], None] | None = None,
    distance: Callable[[int, int], float] = time_distance,
    rule: str = "surface",
) -> tuple[PseudoGaussianField, list[int], list[np.ndarray]]:
    """Greedy ``auto``: frame 0, then the least-covered frame, until all reach ``coverage`` or ``max_refs``.

    ``build(r)`` makes the reference field of frame r (tracks or poses). Returns the fused field, the
    chosen frames and the coverage per frame after each step (for reports)."""
    parts = [build(0)]
    history = []
    while True:
        fused = fuse_references(parts, distance, rule)
        cov = landing_coverage(fused)
        history.append(cov)
        refs = [p.frame for p in parts]
        if on_step is not None:
            on_step(refs, cov)
        if cov.min() >= coverage or len(parts) >= min(max_refs, num_frames):
            return fused, refs, history
        order = [k for k in np.argsort(cov, kind="stable") if int(k) not in refs]
        if not order:
            return fused, refs, history
        parts.append(build(int(order[0])))


def pixel_of(field: PseudoGaussianField) -> np.ndarray:  # [N, 2] int (row, col)
    """The source pixel (row, col) of every Gaussian in its reference frame."""
    H, W = field.image_size
    n = np.arange(field.num_gaussians) % (H * W)
    return np.stack([n // W, n % W], axis=-1)


def reference_mask(field: PseudoGaussianField, mask: np.ndarray) -> np.ndarray:  # [N] bool
    """An object mask ([T,H,W] or [H,W]) read at every Gaussian's own reference frame and pixel: the
    Gaussians of the object in a multi-reference field (for edits)."""
    mask = np.asarray(mask, bool)
    rc = pixel_of(field)
    if mask.ndim == 2:
        return mask[rc[:, 0], rc[:, 1]]
    ref = field.reference if field.reference is not None else np.zeros(field.num_gaussians, np.int32)
    return mask[ref, rc[:, 0], rc[:, 1]]
