"""The compact ``field.npz`` (``format="gsdit-field"``, ``version=2``): what :func:`save_field` writes.

A field of T frames and N Gaussians holds T·N positions, almost all of them on the ray of their own
source pixel (depth fields: exactly) or close to it (track fields: the pixel moved). The compact file
stores every alive entry (t, n) — in the order of ``np.nonzero(alive)`` — by its projection through K
relative to Gaussian n's own pixel centre (pixel n mod H·W of its reference frame, centre (x+0.5, y+0.5)):

    shape          [2] int64     (T, N)
    alive_bits     uint8         np.packbits(alive.ravel()); absent: every entry is alive (alive = None)
    w              [M] float16   (K·X)₃ of each of the M alive entries: the depth z for a usual K
    disp           [M, 2] int16  round((u, v) − pixel centre) / disp_step), u, v the projection K·X / w;
                                 absent when zero everywhere (a depth field's points are their pixels' rays)
    disp_step      float64       px per disp unit (1/32: at most 1/64 px of reprojection error)
    exact_index    [S] int64     alive entries that this cannot hold within tolerance (w ≤ 1e-3, behind the
    exact_positions [S, 3] float32  camera, a displacement beyond ±1024 px, a float16 depth error over
                                 0.05 %): their positions, exactly
    colors         uint8 (exactly k/255 colours) or float16/float32; colors_layout "gaussian" ([N,3]) or
                   "alive" ([M,3]: the colours of the alive entries of a [T,N,3] field, float16 if not uint8)
    scales, opacities, footprint  float32 [N] (or one 0-d value when the same for all), reference (uint8,
                   int16 or int32: the smallest that holds T), K, image_size, source

Decoding is X = w · K⁻¹ (centre + disp·disp_step, 1). Positions (and [T,N,3] colours) of entries that are
not alive are not stored: they read back as 0. Round trip: alive positions within 1/64 px of reprojection
and 0.05 % of depth (the exact list takes the rest), alive/reference/K/image_size/source exact, uint8
colours exact. 49 frames of 320×512: about 41 MB for a depth field (the DESIGN.md layout: 202 MB).

:func:`encode_field` turns a field into these arrays, :func:`decode_field` checks and decodes them into the
field's constructor arguments; both work on plain arrays (``gsdit.field.field`` calls them).
"""

from __future__ import annotations

import os

import numpy as np

from gsdit.errors import InputError

__all__ = ["FORMAT", "VERSION", "DISP_STEP", "encode_field", "decode_field", "is_compact"]

FORMAT = "gsdit-field"
VERSION = 2
DISP_STEP = 1.0 / 32.0  # px per displacement unit: rounding costs at most 1/64 px
DEPTH_TOL = 5e-4  # relative float16 depth error above which an entry is kept exactly
MIN_W = 1e-3  # entries nearer than this (or behind the camera) are kept exactly
_I16 = 32767


def is_compact(arrays: dict) -> bool:
    """Whether the arrays of an .npz are a compact field file (it carries the format marker)."""
    return "format" in arrays


def _pixel_centres(n: np.ndarray, H: int, W: int) -> tuple[np.ndarray, np.ndarray]:
    pix = n % (H * W)
    return (pix % W).astype(np.float32) + 0.5, (pix // W).astype(np.float32) + 0.5


def _uint8_colours(c: np.ndarray) -> np.ndarray | None:
    """``c`` as uint8 when every value is exactly k/255 in float32 (colours of uint8 frames), else None."""
    q = np.rint(c * np.float32(255)).astype(np.uint8)
    return q if np.array_equal(q.astype(np.float32) / np.float32(255), c) else None


def _const(a: np.ndarray) -> np.ndarray:
    """A per-Gaussian [N] array as one 0-d value when it is the same for every Gaussian."""
    return a[:1].reshape(()) if a.ndim == 1 and a.size and np.all(a == a[0]) else a


def _per_gaussian(z: dict, key: str, path, N: int, required: bool = True) -> np.ndarray | None:
    """``z[key]`` as an [N] (or [N, 3]) array; a 0-d value is every Gaussian's."""
    if key not in z:
        if required:
            raise InputError(f"{path}: compact field file lacks {key}")
        return None
    a = z[key]
    if a.dtype.kind != "f":
        raise InputError(f"{path}: field {key} must be floats, got {a.dtype}")
    return np.full(N, a, np.float32) if a.shape == () else a


def encode_field(field) -> dict[str, np.ndarray]:
    """The arrays of the compact file of ``field`` (a :class:`~gsdit.field.field.PseudoGaussianField`)."""
    T, N = field.positions.shape[:2]
    H, W = field.image_size
    K = np.asarray(field.K, np.float64)
    arrays: dict[str, np.ndarray] = dict(
        format=np.asarray(FORMAT),
        version=np.asarray(VERSION, np.int64),
        shape=np.asarray([T, N], np.int64),
        image_size=np.asarray([H, W], np.int64),
        K=K,
        source=np.asarray(field.source),
        scales=_const(field.scales),
        opacities=_const(field.opacities),
        disp_step=np.asarray(DISP_STEP, np.float64),
    )
    # 1. Which entries: the alive ones, in np.nonzero order (t-major).
    if field.alive is None:
        P = field.positions.reshape(-1, 3)
        n = np.tile(np.arange(N, dtype=np.int64), T)
    else:
        arrays["alive_bits"] = np.packbits(field.alive.reshape(-1))
        flat = np.flatnonzero(field.alive)
        P = field.positions.reshape(-1, 3)[flat]
        n = flat % N
    # 2. Positions: projection through K relative to the own pixel centre, depth in float16.
    Kf = K.astype(np.float32)
    X, Y, Z = P[:, 0], P[:, 1], P[:, 2]
    w = Kf[2, 0] * X + Kf[2, 1] * Y + Kf[2, 2] * Z
    cx, cy = _pixel_centres(n, H, W)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        dx = (Kf[0, 0] * X + Kf[0, 1] * Y + Kf[0, 2] * Z) / w - cx
        dy = (Kf[1, 0] * X + Kf[1, 1] * Y + Kf[1, 2] * Z) / w - cy
        qx, qy = np.rint(dx / np.float32(DISP_STEP)), np.rint(dy / np.float32(DISP_STEP))
        w16 = w.astype(np.float16)
        ok = (w > MIN_W) & (np.abs(qx) <= _I16) & (np.abs(qy) <= _I16)
        ok &= np.abs(w16.astype(np.float32) - w) <= np.float32(DEPTH_TOL) * w
    exact = np.flatnonzero(~ok)
    w16[exact] = 0
    arrays["w"] = w16
    if exact.size:
        qx[exact] = 0
        qy[exact] = 0
    if np.any(qx) or np.any(qy):
        arrays["disp"] = np.stack([qx, qy], -1).astype(np.int16)
    arrays["exact_index"] = exact.astype(np.int64)
    arrays["exact_positions"] = P[exact].astype(np.float32)
    # 3. Colours: uint8 when they are (exactly) colours of uint8 frames.
    if field.colors.ndim == 2:
        c, layout = field.colors, "gaussian"
    else:
        c = field.colors.reshape(-1, 3) if field.alive is None else field.colors.reshape(-1, 3)[flat]
        layout = "alive"
    c8 = _uint8_colours(c)
    arrays["colors"] = c8 if c8 is not None else c.astype(np.float16 if layout == "alive" else np.float32)
    arrays["colors_layout"] = np.asarray(layout)
    # 4. The per-Gaussian rest.
    if field.reference is not None:
        dtype = np.uint8 if T <= 256 else np.int16 if T <= _I16 else np.int32
        arrays["reference"] = field.reference.astype(dtype)
    if field.footprint is not None:
        arrays["footprint"] = _const(field.footprint)
    return arrays


def _get(z: dict, key: str, path, dtypes: tuple, shape: tuple | None = None) -> np.ndarray:
    if key not in z:
        raise InputError(f"{path}: compact field file lacks {key}")
    a = z[key]
    if a.dtype not in [np.dtype(d) for d in dtypes]:
        raise InputError(f"{path}: field {key} must be {'/'.join(map(str, dtypes))}, got {a.dtype}")
    if shape is not None and a.shape != shape:
        raise InputError(f"{path}: field {key} must have shape {shape}, got {a.shape}")
    return a


def _text(z: dict, key: str, path) -> str:
    a = z.get(key)
    if a is None or a.shape != () or a.dtype.kind != "U":
        raise InputError(f"{path}: field {key} must be a string")
    return str(a)


def decode_field(z: dict[str, np.ndarray], path: str | os.PathLike) -> dict:
    """The constructor arguments of the field stored in compact arrays ``z`` (read from ``path``).

    Refuses (:class:`InputError` naming ``path``) another format or version, arrays of the wrong type or
    length for the packed alive count, indices out of range and non-positive stored depths.
    """
    # 1. Marker and sizes.
    if _text(z, "format", path) != FORMAT:
        raise InputError(f"{path}: not a {FORMAT} file (format {str(z['format'])!r})")
    version = z.get("version")
    if version is None or version.shape != () or version.dtype.kind not in "iu" or int(version) != VERSION:
        raise InputError(f"{path}: unsupported field file version {version} (this gsdit reads {VERSION})")
    shape = _get(z, "shape", path, ("int64", "int32"), (2,))
    T, N = int(shape[0]), int(shape[1])
    if T < 1 or N < 0:
        raise InputError(f"{path}: field shape must be T >= 1 frames and N >= 0 Gaussians, got {T}, {N}")
    size = _get(z, "image_size", path, ("int64", "int32"), (2,))
    H, W = int(size[0]), int(size[1])
    if H < 1 or W < 1:
        raise InputError(f"{path}: field image_size must be positive, got {(H, W)}")
    # 2. Which entries are alive.
    if "alive_bits" in z:
        bits = _get(z, "alive_bits", path, ("uint8",), (-(-T * N // 8),))
        alive = np.unpackbits(bits, count=T * N).astype(bool).reshape(T, N)
        flat = np.flatnonzero(alive)
        M = flat.size
    else:
        alive, flat, M = None, None, T * N
    # 3. Positions.
    w16 = _get(z, "w", path, ("float16",), (M,))
    exact_index = _get(z, "exact_index", path, ("int64", "int32"))
    if exact_index.ndim != 1 or (exact_index.size and (exact_index.min() < 0 or exact_index.max() >= M)):
        raise InputError(f"{path}: field exact_index must list alive entries 0..{M - 1}")
    exact_positions = _get(z, "exact_positions", path, ("float32",), (exact_index.size, 3))
    coded = np.ones(M, bool)
    coded[exact_index] = False
    w = w16.astype(np.float32)
    if not np.all(np.isfinite(w[coded]) & (w[coded] > 0)):
        raise InputError(f"{path}: field w holds non-positive or non-finite depths")
    step = _get(z, "disp_step", path, ("float64", "float32"), ())
    if not (np.isfinite(step) and 0 < step <= 1):
        raise InputError(f"{path}: field disp_step must be in (0, 1], got {step}")
    n = np.tile(np.arange(N, dtype=np.int64), T) if flat is None else flat % N
    u, v = _pixel_centres(n, H, W)
    if "disp" in z:
        disp = _get(z, "disp", path, ("int16",), (M, 2))
        u += disp[:, 0].astype(np.float32) * np.float32(step)
        v += disp[:, 1].astype(np.float32) * np.float32(step)
    K = _get(z, "K", path, ("float64", "float32"), (3, 3)).astype(np.float64)
    if not np.all(np.isfinite(K)) or abs(np.linalg.det(K)) < 1e-12:
        raise InputError(f"{path}: field K must be a finite invertible 3x3 matrix")
    Ki = np.linalg.inv(K).astype(np.float32)
    P = np.empty((M, 3), np.float32)
    for i in range(3):
        P[:, i] = (Ki[i, 0] * u + Ki[i, 1] * v + Ki[i, 2]) * w
    P[exact_index] = exact_positions
    positions = np.zeros((T * N, 3), np.float32)
    if flat is None:
        positions[:] = P
    else:
        positions[flat] = P
    # 4. Colours.
    layout = _text(z, "colors_layout", path)
    if layout not in ("gaussian", "alive"):
        raise InputError(f"{path}: field colors_layout must be 'gaussian' or 'alive', got {layout!r}")
    c = _get(z, "colors", path, ("uint8", "float16", "float32"), (N if layout == "gaussian" else M, 3))
    c = c.astype(np.float32) / np.float32(255) if c.dtype == np.uint8 else c.astype(np.float32)
    if layout == "alive":
        colors = np.zeros((T * N, 3), np.float32)
        if flat is None:
            colors[:] = c
        else:
            colors[flat] = c
        c = colors.reshape(T, N, 3)
    # 5. The per-Gaussian rest (the field's own checks follow).
    reference = z.get("reference")
    if reference is not None and (reference.shape != (N,) or reference.dtype.kind not in "iu"):
        got = f"{reference.dtype} {reference.shape}"
        raise InputError(f"{path}: field reference must be [{N}] integers, got {got}")
    return dict(
        positions=positions.reshape(T, N, 3),
        colors=c,
        scales=_per_gaussian(z, "scales", path, N),
        opacities=_per_gaussian(z, "opacities", path, N),
        K=K,
        image_size=(H, W),
        source=_text(z, "source", path),
        alive=alive,
        reference=reference,
        footprint=_per_gaussian(z, "footprint", path, N, required=False),
    )
