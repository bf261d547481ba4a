"""Public entry point of the Gaussian rasterizer: input checks, backend choice, output kind.

The semantics are those of 3D Gaussian splatting (Kerbl et al., SIGGRAPH 2023, Sec. 4 and its CUDA
rasterizer), fixed here once for every backend:

1. **Projection.** A Gaussian with camera-space mean (x, y, z) (OpenCV axes, z forward) and axis-aligned
   standard deviations (sx, sy, sz) projects to the pixel-space mean u = fx·x/z + cx, v = fy·y/z + cy and
   the EWA covariance (Zwicker et al. 2002) Σ2D = J Σ3D Jᵀ + 0.3·I, with the perspective Jacobian
   J = [[fx/z, 0, −fx·x/z²], [0, fy/z, −fy·y/z²]] (not clamped to the view frustum) and Σ3D = diag(s²).
   The +0.3 px² is the screen-space dilation of 3DGS (gsplat's ``eps2d``); ``eps2d=`` sets another
   (in [0, 100] px²) — the field renderer's adaptive sizing draws with 0.1 (:mod:`gsdit.field.sizing`).
2. **Footprint.** radius r = ceil(3·sqrt(λmax(Σ2D))) pixels (exact eigenvalue). As in the 3DGS and gsplat
   CUDA code the footprint selects *tiles*: a Gaussian is evaluated at every pixel of every 16×16 tile
   (tile (tx, ty) covers x ∈ [16·tx, 16·tx + 16), y likewise) that the square [u−r, u+r]×[v−r, v+r]
   overlaps, i.e. tx ∈ [floor(u/16 − r/16), ceil(u/16 + r/16)) clamped to the image (``TILE_SIZE``).
3. **Culling.** z ≤ ``NEAR_PLANE`` (0.01 m; no far plane), footprints that overlap no tile (fully
   off-screen), and Gaussians whose projection overflows (non-finite u, v or conic) are dropped.
   Gaussians whose footprint overlaps the image partially are kept.
4. **Alpha.** At the pixel centre p = (j + 0.5, i + 0.5), d = p − (u, v):
   α = min(0.99, o·exp(−½ dᵀ Σ2D⁻¹ d)); fragments with α < 1/255 are skipped.
5. **Compositing.** Front to back by camera z (ties by input index). With T the transmittance so far,
   a fragment first computes T' = T·(1 − α); if T' < 1e-4 the pixel stops *before* adding it, otherwise
   it adds weight w = α·T and sets T = T'.
6. **Outputs.** rgb = Σ w_i c_i + T_final·background (black by default); alpha = 1 − T_final (coverage);
   depth = Σ w_i z_i / Σ w_i where some fragment was added (the normalised expected z), else 0.

Input (refused with :class:`~gsdit.errors.InputError` before any work): means finite; colours finite
and within [0, 1]; opacities finite and within [0, ``MAX_OPACITY``] (above 1 only the 0.99 clamp of
step 4 limits α); scales finite and within [0, ``MAX_SCALE``] (10⁶ m — a Gaussian
wider than that is not a splat, and its Σ2D would overflow float32); width·height at most
``MAX_PIXELS`` (2²⁶ ≈ 67 M pixels, checked before the output is allocated). The projection (steps 1–2)
is computed in float64 by every backend and rounded to the compositing precision, so a huge but
accepted Gaussian (scale 10⁶ m) covers the image with α = min(0.99, o) in every backend alike.

Backends: ``"cpu"`` (numba tile rasterizer, :mod:`gsdit.render.cpu`), ``"torch"`` (the readable reference
twin, :mod:`gsdit.render.reference`), ``"gsplat"`` (CUDA kernels of the gsplat package,
:mod:`gsdit.render.gsplat_backend`). ``"auto"`` picks gsplat when CUDA is available and gsplat imports,
else cpu. They agree to float32 rounding (~1e-5), except at the rare pixels where a fragment lands within
rounding of the 1/255 skip or the 1e-4 stop, which float32 and float64 arithmetic may decide differently
(then by up to ~α·T there; a few pixels in 10⁵ on dense scenes), and the gsplat backend's documented
exceptions.
"""

from __future__ import annotations

import functools
import importlib.util
import logging
import operator
from dataclasses import dataclass
from typing import Any

import numpy as np

from gsdit.errors import InputError
from gsdit.render.constants import BACKENDS, EPS2D, MAX_OPACITY, MAX_PIXELS, MAX_SCALE

MAX_EPS2D = 100.0  # px²: a larger dilation is not a splat any more

__all__ = ["RenderOutput", "gsplat_available", "rasterize"]

logger = logging.getLogger(__name__)


@dataclass
class RenderOutput:
    """A rendered view; numpy float32 arrays or torch float32 tensors (the kind of the input ``means``)."""

    rgb: Any  # [H, W, 3] colour composited over the background
    alpha: Any  # [H, W] coverage 1 − T_final
    depth: Any  # [H, W] normalised expected camera z (0 where nothing was drawn)


@functools.cache
def gsplat_available() -> bool:
    """True when CUDA is available to torch and the gsplat package imports (checked once)."""
    if importlib.util.find_spec("gsplat") is None:
        return False
    try:
        import torch

        if not torch.cuda.is_available():
            return False
        import gsplat  # noqa: F401
    except Exception as err:  # a broken install must not break "auto"
        logger.info("gsplat backend unavailable: %s", err)
        return False
    return True


def _is_tensor(x: Any) -> bool:
    import sys

    torch = sys.modules.get("torch")  # never import torch just to test a numpy array
    return torch is not None and isinstance(x, torch.Tensor)


def _shape(name: str, x: Any) -> tuple[int, ...]:
    if not _is_tensor(x):
        x = np.asarray(x)
        if x.dtype == object or not (np.issubdtype(x.dtype, np.number) or x.dtype == bool):
            raise InputError(f"{name} must be a numeric array, got dtype {x.dtype}")
        if np.iscomplexobj(x):
            raise InputError(f"{name} must be real, got dtype {x.dtype}")
    return tuple(int(s) for s in x.shape)


def _to_numpy(x: Any, dtype: type = np.float32) -> np.ndarray:
    if _is_tensor(x):
        x = x.detach().cpu().numpy()
    return np.ascontiguousarray(x, dtype=dtype)


def _check_int(name: str, value: Any) -> int:
    if isinstance(value, bool):
        raise InputError(f"{name} must be a positive integer, got {value!r}")
    try:
        v = operator.index(value)
    except TypeError:
        raise InputError(f"{name} must be a positive integer, got {value!r}") from None
    if v <= 0:
        raise InputError(f"{name} must be a positive integer, got {v}")
    return v


def _check_values(name: str, x: Any, lo: float | None, hi: float | None, what: str) -> None:
    """Every entry of ``x`` finite and within [lo, hi] (None: unbounded), else InputError naming ``name``."""
    if _is_tensor(x):
        if x.numel() == 0:
            return
        x = x.detach()
        if not x.is_floating_point():
            x = x.double()
        finite = bool(x.isfinite().all())
        x_min, x_max = (float(x.min()), float(x.max())) if finite else (0.0, 0.0)
    else:
        x = np.asarray(x)
        if x.size == 0:
            return
        finite = bool(np.isfinite(x).all())
        x_min, x_max = (float(x.min()), float(x.max())) if finite else (0.0, 0.0)
    if not finite:
        raise InputError(f"{name} must be finite, got non-finite entries")
    if (lo is not None and x_min < lo) or (hi is not None and x_max > hi):
        raise InputError(f"{name} must be {what}, got values in [{x_min:g}, {x_max:g}]")


def _check_inputs(means, colors, opacities, scales, K, width, height, background, backend):
    """Validate shapes and values; return (width, height, K float64 [3,3], background float32 [3])."""
    if backend not in BACKENDS:
        raise InputError(f"backend must be one of {', '.join(BACKENDS)}; got {backend!r}")
    ms = _shape("means", means)
    if len(ms) != 2 or ms[1] != 3:
        raise InputError(f"means must have shape (N, 3), got {ms}")
    n = ms[0]
    cs = _shape("colors", colors)
    if cs != (n, 3):
        raise InputError(f"colors must have shape ({n}, 3) to match means, got {cs}")
    cdtype = str(colors.dtype if _is_tensor(colors) else np.asarray(colors).dtype)
    if "int" in cdtype or "bool" in cdtype:
        raise InputError(f"colors must be floats in [0, 1], got dtype {cdtype}")
    os_ = _shape("opacities", opacities)
    if os_ != (n,):
        raise InputError(f"opacities must have shape ({n},) to match means, got {os_}")
    ss = _shape("scales", scales)
    if ss not in ((n,), (n, 3)):
        raise InputError(f"scales must have shape ({n},) or ({n}, 3) to match means, got {ss}")
    if _shape("K", K) != (3, 3):
        raise InputError(f"K must have shape (3, 3), got {_shape('K', K)}")
    K64 = _to_numpy(K, np.float64)
    if not np.all(np.isfinite(K64)):
        raise InputError("K must be finite, got non-finite entries")
    fx, fy = K64[0, 0], K64[1, 1]
    if fx <= 0 or fy <= 0:
        raise InputError(f"K must have positive focal lengths, got fx={fx:g}, fy={fy:g}")
    if K64[0, 1] != 0 or K64[1, 0] != 0 or np.any(K64[2] != (0.0, 0.0, 1.0)):
        raise InputError("K must have the form [[fx, 0, cx], [0, fy, cy], [0, 0, 1]] (no skew)")
    width = _check_int("width", width)
    height = _check_int("height", height)
    if width * height > MAX_PIXELS:
        raise InputError(
            f"width x height = {width}x{height} exceeds the rasterizer's limit of {MAX_PIXELS} pixels"
        )
    _check_values("means", means, None, None, "finite")
    _check_values("colors", colors, 0.0, 1.0, "within [0, 1]")
    _check_values("opacities", opacities, 0.0, MAX_OPACITY, f"within [0, {MAX_OPACITY:g}]")
    _check_values("scales", scales, 0.0, MAX_SCALE, f"within [0, {MAX_SCALE:g}] metres")
    if background is None:
        bg = np.zeros(3, np.float32)
    else:
        if _shape("background", background) != (3,):
            raise InputError(f"background must have shape (3,), got {_shape('background', background)}")
        bg = _to_numpy(background)
        if not np.all(np.isfinite(bg)):
            raise InputError("background must be finite")
    return width, height, K64, bg


def rasterize(
    means: Any,  # [N, 3] camera-space centres (OpenCV axes, z forward), metres
    colors: Any,  # [N, 3] float in [0, 1]
    opacities: Any,  # [N]
    scales: Any,  # [N] isotropic or [N, 3] axis-aligned (camera axes) standard deviations, metres
    K: Any,  # [3, 3] intrinsics, pixel centres at +0.5
    width: int,
    height: int,
    background: Any = None,  # [3] colour behind the Gaussians; black by default
    backend: str = "auto",
    eps2d: float = EPS2D,  # px²: the screen-space dilation (3DGS: 0.3)
) -> RenderOutput:
    """Render camera-space Gaussians to an image with 3D Gaussian splatting semantics (module docstring).

    Accepts numpy arrays or torch tensors. Returns :class:`RenderOutput` with rgb [H, W, 3], alpha [H, W]
    and depth [H, W] as float32 numpy arrays when ``means`` is not a torch tensor, else as float32
    tensors on the device of ``means``. Raises :class:`gsdit.errors.InputError` for malformed input.
    """
    # 1. Check the input and choose the backend.
    try:
        eps2d = float(eps2d)
    except (TypeError, ValueError):
        raise InputError(f"eps2d must be a number, got {eps2d!r}") from None
    if not (np.isfinite(eps2d) and 0 <= eps2d <= MAX_EPS2D):
        raise InputError(f"eps2d must be a finite number in [0, {MAX_EPS2D:g}] px², got {eps2d}")
    width, height, K64, bg = _check_inputs(
        means, colors, opacities, scales, K, width, height, background, backend
    )
    torch_out = _is_tensor(means)
    if backend == "auto":
        backend = "gsplat" if gsplat_available() else "cpu"

    # 2. Render with the backend.
    # The backends are imported when used: cpu needs numba, the others torch.
    if backend == "cpu":
        from gsdit.render.cpu import rasterize_cpu

        rgb, alpha, depth = rasterize_cpu(
            _to_numpy(means), _to_numpy(colors), _to_numpy(opacities), _to_numpy(scales), K64,
            width, height, bg, eps2d,
        )  # fmt: skip
    else:
        import torch

        if backend == "torch":
            from gsdit.render.reference import rasterize_reference as render

            device = means.device if torch_out else torch.device("cpu")
            dtype = torch.float64 if str(means.dtype).endswith("float64") else torch.float32
        else:  # gsplat
            if not gsplat_available():
                raise InputError("backend 'gsplat' needs CUDA and the gsplat package (pip install gsplat)")
            from gsdit.render.gsplat_backend import rasterize_gsplat as render

            device = means.device if torch_out and means.device.type == "cuda" else torch.device("cuda")
            dtype = torch.float32

        def t(x: Any) -> torch.Tensor:
            return torch.as_tensor(x).to(device=device, dtype=dtype)

        with torch.no_grad():
            rgb, alpha, depth = render(
                t(means), t(colors), t(opacities), t(scales), t(K64), width, height, t(bg), eps2d
            )

    # 3. Return the kind of the input.
    return RenderOutput(*(_as_kind(x, means, torch_out) for x in (rgb, alpha, depth)))


def _as_kind(x: Any, means: Any, torch_out: bool) -> Any:
    if torch_out:
        import torch

        return torch.as_tensor(x).to(device=means.device, dtype=torch.float32)
    return _to_numpy(x)
