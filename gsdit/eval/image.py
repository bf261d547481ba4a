"""Image metrics of the re-rendered videos: PSNR, SSIM and LPIPS, optionally restricted to a mask.

GS-DiT reports PSNR / SSIM / LPIPS of generated frames against ground-truth views; the guidance renders
only cover part of each frame, so PSNR and SSIM also take a coverage mask.

- :func:`psnr`: ``10 log10(R² / MSE)``, the MSE taken over the masked pixels and all channels.
- :func:`ssim`: Wang et al. 2004, computed exactly as scikit-image's
  ``structural_similarity(a, b, gaussian_weights=True, sigma=1.5, use_sample_covariance=False,
  data_range=1, channel_axis=-1)``: per channel, local statistics under a Gaussian window (σ = 1.5,
  truncated at 3.5σ, so radius 5: 11×11) with reflected borders, K1 = 0.01, K2 = 0.03, the SSIM map
  averaged after cropping a 5-pixel border strip, then averaged over channels. With a mask the map
  (averaged over channels) is averaged over the mask pixels inside that same cropped interior, so an
  all-true mask gives the unmasked value.
- :func:`lpips_distance`: Zhang et al. 2018 through the optional ``lpips`` package. It runs only when
  the package and the pretrained weights are on this machine; otherwise it raises
  :class:`LPIPSUnavailable` naming where it looked, and never returns a stand-in value.

Inputs are float images in [0, 1], [H, W, C] (or [H, W]), as NumPy arrays or torch tensors. An empty
mask gives NaN.
"""

from __future__ import annotations

import functools
import logging
from pathlib import Path
from typing import Any

import numpy as np
from scipy.ndimage import gaussian_filter

from gsdit.errors import InputError

__all__ = [
    "LPIPSUnavailable",
    "LPIPS_BACKBONE_FILES",
    "psnr",
    "ssim",
    "ssim_map",
    "lpips_distance",
    "lpips_weight_paths",
]

logger = logging.getLogger(__name__)

SSIM_SIGMA = 1.5
SSIM_TRUNCATE = 3.5
SSIM_RADIUS = int(SSIM_TRUNCATE * SSIM_SIGMA + 0.5)  # 5, as scipy.ndimage sizes the kernel
SSIM_K1 = 0.01
SSIM_K2 = 0.03

LPIPS_BACKBONE_FILES: dict[str, str] = {
    "alex": "alexnet-owt-7be5be79.pth",
    "vgg": "vgg16-397923af.pth",
    "squeeze": "squeezenet1_1-b8a52dc0.pth",
}
"""The torchvision ImageNet checkpoints that lpips' backbones load, by ``net``."""


class LPIPSUnavailable(RuntimeError):
    """LPIPS cannot be computed here: the lpips package or its weights are missing."""


def _to_numpy(name: str, x: Any) -> np.ndarray:
    if hasattr(x, "detach"):  # torch.Tensor
        x = x.detach().cpu().numpy()
    a = np.asarray(x, dtype=np.float64)
    if a.ndim == 2:
        a = a[..., None]
    if a.ndim != 3:
        raise InputError(f"{name} must be an image [H, W, C] or [H, W], got shape {a.shape}")
    return a


def _pair(a: Any, b: Any, mask: Any | None) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    x, y = _to_numpy("a", a), _to_numpy("b", b)
    if x.shape != y.shape:
        raise InputError(f"images a {x.shape} and b {y.shape} must have the same shape")
    m = None
    if mask is not None:
        if hasattr(mask, "detach"):
            mask = mask.detach().cpu().numpy()
        m = np.asarray(mask)
        if m.ndim == 3 and m.shape[-1] == 1:
            m = m[..., 0]
        if m.shape != x.shape[:2]:
            raise InputError(f"mask must be {x.shape[:2]} like the images, got {m.shape}")
        m = m.astype(bool)
    return x, y, m


def psnr(
    a: Any,  # [H, W, C] float in [0, data_range]
    b: Any,  # [H, W, C]
    mask: Any | None = None,  # [H, W] bool: pixels to count
    data_range: float = 1.0,
) -> float:
    """Peak signal-to-noise ratio in dB, over the masked pixels (× channels); inf for identical images."""
    x, y, m = _pair(a, b, mask)
    sq = np.square(x - y)  # [H, W, C]
    if m is not None:
        sq = sq[m]  # [P, C]
    if sq.size == 0:
        return float("nan")
    mse = float(np.mean(sq))
    if mse == 0.0:
        return float("inf")
    return float(10.0 * np.log10(data_range**2 / mse))


def ssim_map(
    a: Any,  # [H, W, C] float in [0, data_range]
    b: Any,  # [H, W, C]
    data_range: float = 1.0,
) -> np.ndarray:  # [H, W, C] float64, uncropped
    """Per-pixel, per-channel SSIM S = (2μxμy + C1)(2σxy + C2) / ((μx² + μy² + C1)(σx² + σy² + C2)).

    μ, σ² and σxy are Gaussian-weighted (σ = 1.5, radius 5, reflected borders) population statistics.
    """
    x, y, _ = _pair(a, b, None)
    if min(x.shape[:2]) < 2 * SSIM_RADIUS + 1:
        raise InputError(f"SSIM needs images of at least {2 * SSIM_RADIUS + 1} px a side, got {x.shape[:2]}")

    def blur(v: np.ndarray) -> np.ndarray:  # the window, per channel (no mixing across C)
        return gaussian_filter(v, sigma=(SSIM_SIGMA, SSIM_SIGMA, 0.0), mode="reflect", truncate=SSIM_TRUNCATE)

    mu_x, mu_y = blur(x), blur(y)
    var_x = blur(x * x) - mu_x * mu_x
    var_y = blur(y * y) - mu_y * mu_y
    cov_xy = blur(x * y) - mu_x * mu_y
    c1, c2 = (SSIM_K1 * data_range) ** 2, (SSIM_K2 * data_range) ** 2
    num = (2.0 * mu_x * mu_y + c1) * (2.0 * cov_xy + c2)
    den = (mu_x * mu_x + mu_y * mu_y + c1) * (var_x + var_y + c2)
    return num / den


def ssim(
    a: Any,  # [H, W, C] float in [0, data_range]
    b: Any,  # [H, W, C]
    mask: Any | None = None,  # [H, W] bool
    data_range: float = 1.0,
) -> float:
    """Mean SSIM as scikit-image computes it (module docstring); with ``mask``, the masked mean."""
    x, y, m = _pair(a, b, mask)
    s = ssim_map(x, y, data_range=data_range)
    r = SSIM_RADIUS
    interior = s[r:-r, r:-r]  # skimage crops the filter radius from every side
    if m is None:
        return float(np.mean(np.mean(interior, axis=(0, 1))))  # per channel, then over channels
    inside = m[r:-r, r:-r]
    if not inside.any():
        return float("nan")
    return float(np.mean(interior.mean(axis=-1)[inside]))


def lpips_weight_paths(net: str = "alex", weights_dir: str | Path | None = None) -> dict[str, Path | None]:
    """Where :func:`lpips_distance` looks for its weights.

    ``backbone``: the torchvision checkpoint, in ``weights_dir`` if given, else in torch hub's cache
    (``$TORCH_HOME/hub/checkpoints``, where torchvision keeps it). ``linear``: lpips' calibrated 1×1 layers
    ``weights/v0.1/<net>.pth`` inside the lpips package (None when the package cannot be imported).
    """
    if net not in LPIPS_BACKBONE_FILES:
        raise InputError(f"net must be one of {tuple(LPIPS_BACKBONE_FILES)}, got {net!r}")
    if weights_dir is None:
        import torch.hub

        base = Path(torch.hub.get_dir()) / "checkpoints"
    else:
        base = Path(weights_dir)
    linear = None
    try:
        import lpips  # noqa: F401  (optional dependency)

        linear = Path(lpips.__file__).resolve().parent / "weights" / "v0.1" / f"{net}.pth"
    except Exception:  # not installed, or torchvision fails to import beside this torch
        pass
    return {"backbone": base / LPIPS_BACKBONE_FILES[net], "linear": linear}


@functools.lru_cache(maxsize=4)
def _lpips_model(net: str, backbone: str, linear: str) -> Any:
    """lpips.LPIPS with the given local weights; never downloads (backbone built random, then loaded)."""
    import lpips
    import torch

    model = lpips.LPIPS(net=net, pretrained=True, pnet_rand=True, model_path=linear, verbose=False)
    state = torch.load(backbone, map_location="cpu", weights_only=True)
    # torchvision keys "features.<i>.<param>" -> lpips keys "net.slice<k>.<i>.<param>" (lpips keeps the
    # torchvision layer index <i> as the module name inside its slices).
    slot = {
        name: f"{slice_name}.{name}"
        for slice_name, sl in model.net.named_children()
        for name, _ in sl.named_children()
    }
    mapped = {}
    for key, value in state.items():
        parts = key.split(".")
        if parts[0] == "features" and parts[1] in slot:
            mapped[".".join([slot[parts[1]], *parts[2:]])] = value
    missing, unexpected = model.net.load_state_dict(mapped, strict=False)
    if missing or unexpected:
        raise LPIPSUnavailable(
            f"LPIPS unavailable: backbone weights at {backbone} do not fit lpips' {net} "
            f"(missing {list(missing)[:3]}, unexpected {list(unexpected)[:3]})"
        )
    return model.eval()


def lpips_distance(
    a: Any,  # [H, W, 3] float in [0, 1]
    b: Any,  # [H, W, 3]
    net: str = "alex",
    weights_dir: str | Path | None = None,
) -> float:
    """LPIPS v0.1 distance (lower is more similar) with the ``net`` backbone ("alex", "vgg", "squeeze").

    Needs the ``lpips`` package (and torchvision) plus the weights found by :func:`lpips_weight_paths`;
    raises :class:`LPIPSUnavailable` naming the missing piece otherwise. Nothing is downloaded.
    """
    x, y, _ = _pair(a, b, None)
    if x.shape[-1] != 3:
        raise InputError(f"LPIPS needs RGB images [H, W, 3], got {x.shape}")
    paths = lpips_weight_paths(net, weights_dir)
    backbone = paths["backbone"]
    if not backbone.is_file():
        raise LPIPSUnavailable(f"LPIPS unavailable: no weights at {backbone}")
    try:
        import lpips  # noqa: F401
    except Exception as exc:
        raise LPIPSUnavailable(
            f"LPIPS unavailable: cannot import the lpips package ({type(exc).__name__}: {exc}); "
            f"it needs `pip install lpips torchvision` (backbone weights found at {backbone})"
        ) from exc
    linear = paths["linear"]
    if linear is None or not linear.is_file():
        raise LPIPSUnavailable(f"LPIPS unavailable: no weights at {linear}")
    import torch

    def to_tensor(v: np.ndarray) -> torch.Tensor:  # [H, W, 3] in [0, 1] -> [1, 3, H, W] in [-1, 1]
        return torch.from_numpy(v.astype(np.float32)).permute(2, 0, 1)[None] * 2.0 - 1.0

    model = _lpips_model(net, str(backbone), str(linear))
    with torch.no_grad():
        d = model(to_tensor(x), to_tensor(y))
    return float(d.reshape(-1)[0])
