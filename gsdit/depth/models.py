"""Monocular depth from transformers depth-estimation models (Depth Anything V2, ZoeDepth, DPT, GLPN, ...).

A :class:`DepthModel` is a predictor in the co-tracker sense: it owns the image processor and the network,
handles batching, ``no_grad``, device/dtype and the resize back to the input resolution; callers pass uint8
frames and get one depth-like map per frame.

What the numbers mean depends on the model; :func:`model_depth_kind` is the one place that decides it from
the model's config (override with ``kind=``):

=========================================  =======================  =========================================
model (config ``model_type``)              kind                      examples
=========================================  =======================  =========================================
``depth_anything``, relative (default)     ``relative-disparity``   depth-anything/Depth-Anything-V2-Small-hf
``depth_anything``, ``depth_estimation_     ``metric``               depth-anything/Depth-Anything-V2-Metric-
type="metric"``                                                      Indoor-Small-hf
``zoedepth``                               ``metric``               Intel/zoedepth-nyu-kitti
``glpn``                                   ``metric``               vinvino02/glpn-nyu
``prompt_depth_anything``                  ``metric``
``dpt`` (MiDaS v3 weights)                 ``relative-disparity``   Intel/dpt-large, Intel/dpt-hybrid-midas
=========================================  =======================  =========================================

Relative outputs are turned into metres by the clip-level scale policy of :mod:`gsdit.depth.scale`.
Only image processors that work without torchvision are usable here (torchvision is not a dependency):
transformers picks its PIL backend when torchvision is missing.
"""

from __future__ import annotations

import logging
import os
import re
from pathlib import Path

import numpy as np
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

from gsdit.depth.scale import DEFAULT_MAX_DEPTH_RATIO, DEFAULT_MEDIAN_DEPTH, DEPTH_KINDS, to_metric
from gsdit.errors import InputError

__all__ = [
    "DepthModel",
    "DEFAULT_DEPTH_MODEL",
    "load_default_depth_model",
    "model_depth_kind",
    "is_model_source",
    "METRIC_MODEL_TYPES",
    "DISPARITY_MODEL_TYPES",
]

log = logging.getLogger(__name__)

DEFAULT_DEPTH_MODEL = "depth-anything/Depth-Anything-V2-Small-hf"
"""The depth model of a clip that has no depth of its own and no ``--depth`` (relative disparity, 25 M
parameters, Apache-2.0; its relative output goes through :mod:`gsdit.depth.scale`). A hub id, downloaded
once into the Hugging Face cache; offline, pass ``--depth DIR`` with a local copy of it instead."""

METRIC_MODEL_TYPES = frozenset({"zoedepth", "glpn", "prompt_depth_anything"})
DISPARITY_MODEL_TYPES = frozenset({"dpt"})


def model_depth_kind(config, kind: str = "auto") -> str:
    """What a depth model predicts: ``"metric"``, ``"relative-disparity"`` or ``"relative-depth"``.

    ``kind`` other than ``"auto"`` is returned as is (after validation); ``"auto"`` applies the table of the
    module docstring to ``config`` (a transformers ``PretrainedConfig``).
    """
    if kind != "auto":
        if kind not in DEPTH_KINDS:
            raise InputError(f"depth kind must be auto or one of {', '.join(DEPTH_KINDS)}, got {kind!r}")
        return kind
    model_type = getattr(config, "model_type", None)
    if model_type == "depth_anything":
        return (
            "metric"
            if getattr(config, "depth_estimation_type", "relative") == "metric"
            else "relative-disparity"
        )
    if model_type in METRIC_MODEL_TYPES:
        return "metric"
    if model_type in DISPARITY_MODEL_TYPES:
        return "relative-disparity"
    raise InputError(
        f"cannot tell whether depth model type {model_type!r} predicts metric depth or relative disparity; "
        f"pass kind= one of {', '.join(DEPTH_KINDS)}"
    )


def is_model_source(source: str | os.PathLike) -> bool:
    """True when ``source`` names a depth model rather than depth files.

    A model is ``hf:<id>``, a folder with config.json, or a string shaped like a hub id (``name`` or
    ``owner/name``) that is not an existing path and has no depth-file suffix.
    """
    s = str(source)
    if s.startswith("hf:"):
        return True
    p = Path(s)
    if p.is_dir():
        return (p / "config.json").is_file()
    if p.exists() or p.suffix.lower() in (".npy", ".npz", ".png"):
        return False
    return re.fullmatch(r"[A-Za-z0-9][\w.-]*(/[\w.-]+)?", s) is not None


def _torch_dtype(dtype):
    import torch

    if dtype is None or isinstance(dtype, torch.dtype):
        return dtype or torch.float32
    names = {
        "float32": torch.float32,
        "fp32": torch.float32,
        "float16": torch.float16,
        "fp16": torch.float16,
        "half": torch.float16,
        "bfloat16": torch.bfloat16,
        "bf16": torch.bfloat16,
    }
    if str(dtype) not in names:
        raise InputError(f"dtype must be one of {', '.join(names)}, got {dtype!r}")
    return names[str(dtype)]


def _device(device: str | None) -> str:
    import torch

    if device in (None, "auto"):
        return "cuda" if torch.cuda.is_available() else "cpu"
    return str(device)


def load_default_depth_model(device: str | None = "cpu", dtype=None, kind: str = "auto") -> DepthModel:
    """:data:`DEFAULT_DEPTH_MODEL`, loaded (from the hub cache, or downloaded), or one InputError line that
    says how to run without the hub. Callers load it before any heavy work, so offline fails first."""
    name = DEFAULT_DEPTH_MODEL
    log.info("no depth given: using the default depth model %s", name)
    try:
        return DepthModel.from_pretrained(name, device=device, dtype=dtype, kind=kind)
    except InputError as e:
        reason = str(e).removeprefix(f"cannot load depth model '{name}': ")
        reason = reason.replace(" (offline? the model is neither a local folder nor in the hub cache)", "")
        reason = reason.rstrip(".")
        raise InputError(
            f"no depth given and the default depth model {name} is not available offline ({reason}): "
            f"pass --depth DIR (a local copy of that model, `huggingface-cli download {name} --local-dir "
            "DIR`) or depth files (.npy/.npz [T,H,W] metres, a folder of 16-bit PNGs)"
        ) from None


class DepthModel:
    """A transformers depth-estimation model with its image processor, as a frames → depth predictor."""

    def __init__(self, model, processor, kind: str, name: str, device: str = "cpu", dtype=None) -> None:
        self.model = model
        self.processor = processor
        self.kind = kind
        self.name = name
        self.device = device
        self.dtype = _torch_dtype(dtype)

    @classmethod
    def from_pretrained(
        cls, name_or_path: str | os.PathLike, device: str | None = "cpu", dtype=None, kind: str = "auto"
    ) -> DepthModel:
        """Load a local model folder (with config.json) or a Hugging Face hub id (``hf:`` prefix allowed)."""
        from transformers import AutoConfig, AutoImageProcessor, AutoModelForDepthEstimation
        from transformers.utils import is_torchvision_available

        name = str(name_or_path)
        if name.startswith("hf:"):
            name = name[3:]
        local = Path(name).is_dir()
        if local and not (Path(name) / "config.json").is_file():
            raise InputError(f"depth model folder {name} has no config.json")
        hint = "" if local else " (offline? the model is neither a local folder nor in the hub cache)"

        def fail(e: Exception) -> InputError:
            msg = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
            return InputError(f"cannot load depth model '{name}': {msg}{hint}")

        torch_dtype = _torch_dtype(dtype)
        dev = _device(device)
        try:
            config = AutoConfig.from_pretrained(name)
        except (OSError, ValueError, KeyError) as e:
            raise fail(e) from None
        kind = model_depth_kind(config, kind)
        try:
            processor = AutoImageProcessor.from_pretrained(
                name, backend=None if is_torchvision_available() else "pil"
            )
        except (OSError, ValueError, KeyError, ImportError) as e:
            raise fail(e) from None
        try:
            model = AutoModelForDepthEstimation.from_pretrained(name, dtype=torch_dtype)
        except (OSError, ValueError, KeyError) as e:
            raise fail(e) from None
        model = model.to(dev).eval()
        if config.model_type != "zoedepth" and getattr(processor, "do_pad", False):
            log.warning("depth model %s pads its input; predictions near the border may be misaligned", name)
        log.info("loaded depth model %s (%s, %s) on %s", name, config.model_type, kind, dev)
        return cls(model, processor, kind, name, dev, torch_dtype)

    # -- inference ---------------------------------------------------------------------------------------
    def _postprocess(self, pred, hw: tuple[int, int]):
        """predicted_depth [B, h, w] → [B, H, W] at the input resolution (bicubic, within the raw range).

        ZoeDepth's processor reflect-pads the input by ``int(√(H/2)·3)`` rows (and columns likewise) before
        resizing; that border is cut off again here.
        """
        import torch.nn.functional as F

        if pred.ndim == 4:
            pred = pred[:, 0]
        pred = pred.float()[:, None]
        lo = pred.amin(dim=(1, 2, 3), keepdim=True)
        hi = pred.amax(dim=(1, 2, 3), keepdim=True)
        H, W = hw
        if self.model.config.model_type == "zoedepth" and getattr(self.processor, "do_pad", False):
            ph, pw = int(np.sqrt(H / 2) * 3), int(np.sqrt(W / 2) * 3)
            pred = F.interpolate(pred, size=(H + 2 * ph, W + 2 * pw), mode="bicubic", align_corners=False)
            pred = pred[:, :, ph : ph + H, pw : pw + W]
        else:
            pred = F.interpolate(pred, size=(H, W), mode="bicubic", align_corners=False)
        # bicubic overshoot must not create negative (i.e. "missing") depth next to edges
        return pred.clamp(lo, hi)[:, 0]

    def predict(
        self,
        frames: np.ndarray,  # [T, H, W, 3] uint8
        batch_size: int = 4,
        progress: bool = True,
    ) -> np.ndarray:  # [T, H, W] float32, raw model output (see self.kind)
        """Run the model on every frame; the output is resized back to (H, W)."""
        import torch

        frames = np.asarray(frames)
        if frames.ndim != 4 or frames.shape[-1] != 3 or frames.dtype != np.uint8 or len(frames) == 0:
            raise InputError(f"frames must be uint8 [T,H,W,3] with T > 0, got {frames.dtype} {frames.shape}")
        if batch_size < 1:
            raise InputError(f"batch_size must be positive, got {batch_size}")
        T, H, W = frames.shape[:3]
        out = np.empty((T, H, W), dtype=np.float32)
        with _progress(progress and T > batch_size, f"depth ({self.name})", T) as advance:
            with torch.inference_mode():
                for b in range(0, T, batch_size):
                    batch = frames[b : b + batch_size]
                    inputs = self.processor(images=list(batch), return_tensors="pt")
                    inputs = {
                        k: v.to(self.device, dtype=self.dtype) if v.is_floating_point() else v.to(self.device)
                        for k, v in inputs.items()
                        if isinstance(v, torch.Tensor)
                    }
                    pred = self.model(**inputs).predicted_depth
                    out[b : b + len(batch)] = self._postprocess(pred, (H, W)).cpu().numpy()
                    advance(len(batch))
        return out

    def predict_depth(
        self,
        frames: np.ndarray,  # [T, H, W, 3] uint8, one clip
        batch_size: int = 4,
        progress: bool = True,
        median_depth: float = DEFAULT_MEDIAN_DEPTH,
        max_depth_ratio: float = DEFAULT_MAX_DEPTH_RATIO,
    ) -> np.ndarray:  # [T, H, W] float32 metres
        """Depth in metres: metric models as predicted, relative ones through the clip-level scale policy."""
        raw = self.predict(frames, batch_size=batch_size, progress=progress)
        return to_metric(raw, self.kind, median_depth=median_depth, max_depth_ratio=max_depth_ratio)


class _progress:
    """A rich progress bar over frames (a no-op when disabled); yields ``advance(n)``."""

    def __init__(self, enabled: bool, description: str, total: int) -> None:
        self.enabled, self.description, self.total = enabled, description, total
        self._bar = None

    def __enter__(self):
        if not self.enabled:
            return lambda n: None
        self._bar = Progress(
            TextColumn("{task.description}"),
            BarColumn(),
            MofNCompleteColumn(),
            TimeRemainingColumn(),
            transient=True,
        )
        self._bar.__enter__()
        task = self._bar.add_task(self.description, total=self.total)
        return lambda n: self._bar.advance(task, n)

    def __exit__(self, *exc) -> None:
        if self._bar is not None:
            self._bar.__exit__(*exc)
