"""GS-DiT training data: (video, guidance, caption) samples, their latent cache, and the appendix baselines.

Input layout (``pairs_dir``)::

    NAME/video.mp4      the original clip (the denoising target)
    NAME/guidance.mp4   the render of its pseudo 4D Gaussian field, same frame count and size
    NAME/caption.txt    its text prompt (may be empty)

:func:`prepare_dataset` crops/resizes both videos alike to ``height × width`` (aspect-preserving centre crop,
then area resampling), keeps the first ``num_frames`` frames, and caches per sample the VAE posterior of the
video, the guidance latents of frames 0, 4, …, num_frames−1 (each encoded on its own,
:mod:`gsdit.dit.guidance`) and the T5 embedding of the caption::

    OUT/manifest.json               {"format": "gsdit-dit-cache", "version": 1, sizes, encodings, samples}
    OUT/empty_prompt.safetensors    prompt_embeds [L, D] of "" (caption dropout / CFG)
    OUT/samples/NAME.safetensors    posterior [T, 2C, h, w] (mean ‖ log-variance), guidance [T, C, h, w],
                                    prompt_embeds [L, D]

Appendix baselines (``guidance_source``), built from the video itself instead of ``guidance.mp4``; the masked
pixels are set to black, as holes in a Gaussian render are:

* ``"inpaint-a"`` — dispersed random masks: each guidance frame is tiled into ``mask_cell``-pixel squares
  (edge cells partial) and exactly round(``mask_ratio`` · N) of its N cells, drawn uniformly without
  replacement and independently per frame, are masked (40% by default, 16-px cells).
* ``"inpaint-b"`` — grid masks: the same with 256 × 256-pixel cells whose grid is shifted by a random offset
  in [0, 256)² per frame, so 40% of the cells of that grid (large blocks) are masked.

Masks are drawn from a generator seeded by (seed, crc32(NAME), frame index), so a cache is reproducible.
"""

from __future__ import annotations

import json
import logging
import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from gsdit.dit.checkpoint import dtype_kwargs, read_meta
from gsdit.dit.guidance import (
    GUIDANCE_ENCODINGS,
    encode_guidance,
    encode_video_posterior,
    frames_to_tensor,
    guidance_frame_indices,
)
from gsdit.errors import InputError
from gsdit.io.atomic import atomic_dir
from gsdit.io.video import read_video, write_video
from gsdit.utils.names import inside

__all__ = [
    "GUIDANCE_SOURCES",
    "CACHE_FORMAT",
    "cell_mask",
    "inpainting_guidance",
    "crop_resize",
    "list_samples",
    "read_manifest",
    "prepare_dataset",
    "CachedGuidanceDataset",
    "EpochSampler",
    "write_synthetic_pairs",
]

logger = logging.getLogger(__name__)

GUIDANCE_SOURCES = ("render", "inpaint-a", "inpaint-b")
CACHE_FORMAT = "gsdit-dit-cache"
_CACHE_VERSION = 1


# ---------------------------------------------------------------------------------------------- masks
def cell_mask(
    height: int, width: int, cell: int, ratio: float, rng: np.random.Generator, random_offset: bool = False
) -> np.ndarray:  # [H, W] bool, True = masked
    """Mask exactly round(ratio · N) of the N cells of a ``cell``-pixel square grid (see module docstring)."""
    if cell < 1:
        raise InputError(f"mask cell size must be >= 1, got {cell}")
    oy, ox = (int(rng.integers(0, cell)), int(rng.integers(0, cell))) if random_offset else (0, 0)
    # cell index of each row / column; with an offset the first cell is partial
    rows = (np.arange(height) + (cell - oy) % cell) // cell
    cols = (np.arange(width) + (cell - ox) % cell) // cell
    n_r, n_c = int(rows[-1]) + 1, int(cols[-1]) + 1
    n = n_r * n_c
    chosen = np.zeros(n, dtype=bool)
    chosen[rng.choice(n, size=int(round(ratio * n)), replace=False)] = True
    return chosen.reshape(n_r, n_c)[rows[:, None], cols[None, :]]


def inpainting_guidance(
    frames: np.ndarray,  # [T, H, W, 3] uint8 guidance frames (already selected: 0, 4, ...)
    kind: str,
    name: str,
    seed: int = 0,
    ratio: float = 0.4,
    mask_cell: int = 16,
    grid_cell: int = 256,
) -> np.ndarray:  # [T, H, W, 3] uint8 with masked pixels black
    """Inpainting-A / -B guidance from the video itself (module docstring)."""
    if kind not in ("inpaint-a", "inpaint-b"):
        raise InputError(f"inpainting kind must be 'inpaint-a' or 'inpaint-b', got {kind!r}")
    out = frames.copy()
    key = zlib.crc32(name.encode())
    for i in range(frames.shape[0]):
        rng = np.random.default_rng([seed, key, i])
        if kind == "inpaint-a":
            m = cell_mask(frames.shape[1], frames.shape[2], mask_cell, ratio, rng)
        else:
            m = cell_mask(frames.shape[1], frames.shape[2], grid_cell, ratio, rng, random_offset=True)
        out[i][m] = 0
    return out


# ---------------------------------------------------------------------------------------------- frames
def crop_resize(frames: np.ndarray, height: int, width: int) -> np.ndarray:  # [T, H, W, 3] -> [T, h, w, 3]
    """Aspect-preserving centre crop to height:width, then area resampling to height × width."""
    import cv2

    t, h, w, _ = frames.shape
    if (h, w) == (height, width):
        return frames
    if h * width > w * height:  # too tall: crop rows
        ch, cw = int(round(w * height / width)), w
    else:
        ch, cw = h, int(round(h * width / height))
    y0, x0 = (h - ch) // 2, (w - cw) // 2
    crop = frames[:, y0 : y0 + ch, x0 : x0 + cw]
    interp = cv2.INTER_AREA if ch >= height else cv2.INTER_LINEAR
    return np.stack([cv2.resize(f, (width, height), interpolation=interp) for f in crop])


def _read_frames(path: Path, num_frames: int) -> np.ndarray:
    frames, _ = read_video(path, max_frames=num_frames)
    if frames.shape[0] < num_frames:
        raise InputError(f"{path}: {frames.shape[0]} frames, need {num_frames}")
    return frames[:num_frames]


def list_samples(pairs_dir: str | Path, need_guidance: bool = True) -> list[Path]:
    """Sample folders of ``pairs_dir`` (sorted), each checked to hold the files of the input layout."""
    root = Path(pairs_dir)
    if not root.is_dir():
        raise InputError(f"pairs_dir {root} is not a directory")
    samples = sorted(p for p in root.iterdir() if p.is_dir() and not p.name.startswith("."))
    if not samples:
        raise InputError(f"pairs_dir {root} holds no sample folders (NAME/video.mp4, ...)")
    need = ["video.mp4", "caption.txt"] + (["guidance.mp4"] if need_guidance else [])
    for s in samples:
        missing = [f for f in need if not (s / f).is_file()]
        if missing:
            raise InputError(f"sample {s} lacks {', '.join(missing)}")
    return samples


# ---------------------------------------------------------------------------------------------- cache
def _load_encoders(model, device, dtype):
    """(vae, tokenizer, text_encoder, max_text_len) from a pipeline object or a base / GS-DiT directory."""
    if hasattr(model, "vae") and hasattr(model, "text_encoder"):
        return model.vae, model.tokenizer, model.text_encoder, model.transformer.config.max_text_seq_length
    from diffusers import AutoencoderKLCogVideoX, CogVideoXTransformer3DModel
    from transformers import AutoTokenizer, T5EncoderModel

    src = str(model)
    meta = read_meta(src)
    tcfg = CogVideoXTransformer3DModel.load_config(src, subfolder="transformer")
    if meta is not None and not (Path(src) / "model_index.json").is_file():
        if meta.base_model is None:
            raise InputError(f"{src}: transformer-only GS-DiT checkpoint without base_model")
        src = meta.base_model
    vae = (
        AutoencoderKLCogVideoX.from_pretrained(src, subfolder="vae", **dtype_kwargs(dtype)).to(device).eval()
    )
    tok = AutoTokenizer.from_pretrained(src, subfolder="tokenizer")
    te = (
        T5EncoderModel.from_pretrained(src, subfolder="text_encoder", **dtype_kwargs(dtype)).to(device).eval()
    )
    return vae, tok, te, int(tcfg.get("max_text_seq_length", 226))


@torch.no_grad()
def _embed(tokenizer, text_encoder, text: str, max_len: int) -> torch.Tensor:  # [L, D]
    ids = tokenizer(
        [text],
        padding="max_length",
        max_length=max_len,
        truncation=True,
        add_special_tokens=True,
        return_tensors="pt",
    ).input_ids
    return text_encoder(ids.to(text_encoder.device))[0][0].float().cpu()


def prepare_dataset(
    pairs_dir: str | Path,
    out_dir: str | Path,
    model,
    *,
    height: int | None = None,
    width: int | None = None,
    num_frames: int = 49,
    guidance_source: str = "render",
    guidance_encoding: str = "single",
    mask_ratio: float = 0.4,
    mask_cell: int = 16,
    grid_cell: int = 256,
    seed: int = 0,
    device: str | torch.device = "cpu",
    dtype: torch.dtype = torch.float32,
    vae_slicing: bool = True,
    vae_tiling: bool = False,
    storage_dtype: torch.dtype = torch.float32,
    overwrite: bool = False,
) -> Path:
    """Encode ``pairs_dir`` (module docstring) into a latent/T5 cache at ``out_dir``; returns ``out_dir``.

    ``model`` is a CogVideoX base or GS-DiT checkpoint (directory or hub id) or a loaded pipeline; its VAE,
    tokenizer and T5 are used. ``height``/``width`` None keep the clips' size (then all samples must share
    it). An existing cache with the same settings is reused; with other settings it is an error unless
    ``overwrite``. The cache is written atomically (all or nothing).
    """
    from safetensors.torch import save_file

    if guidance_source not in GUIDANCE_SOURCES:
        raise InputError(f"guidance_source must be one of {GUIDANCE_SOURCES}, got {guidance_source!r}")
    if guidance_encoding not in GUIDANCE_ENCODINGS:
        raise InputError(f"guidance_encoding must be one of {GUIDANCE_ENCODINGS}, got {guidance_encoding!r}")
    try:
        idx = guidance_frame_indices(num_frames)
    except ValueError as e:
        raise InputError(str(e)) from None
    for name, v in (("height", height), ("width", width)):
        if v is not None and (v <= 0 or v % 16):
            raise InputError(f"{name} must be a positive multiple of 16, got {v}")
    samples = list_samples(pairs_dir, need_guidance=guidance_source == "render")
    out_dir = Path(out_dir)
    settings = dict(
        num_frames=num_frames,
        guidance_source=guidance_source,
        guidance_encoding=guidance_encoding,
        guidance_stride=4,
        mask=dict(ratio=mask_ratio, mask_cell=mask_cell, grid_cell=grid_cell, seed=seed)
        if guidance_source != "render"
        else None,
        model=str(model) if isinstance(model, str | Path) else type(model).__name__,
        requested_size=[height, width],
    )
    manifest_file = out_dir / "manifest.json"
    if manifest_file.is_file() and not overwrite:
        old = read_manifest(out_dir)
        if old.get("settings") == settings and [s["name"] for s in old["samples"]] == [
            s.name for s in samples
        ]:
            logger.info("reusing latent cache %s", out_dir)
            return out_dir
        raise InputError(f"cache {out_dir} was made with other settings or samples; pass overwrite=True")

    vae, tok, te, max_len = _load_encoders(model, device, dtype)
    if vae_slicing:
        vae.enable_slicing()
    if vae_tiling:
        vae.enable_tiling()
    entries = []
    size = None
    with atomic_dir(out_dir) as tmp:
        (tmp / "samples").mkdir()
        for s in samples:
            video = _read_frames(s / "video.mp4", num_frames)
            if guidance_source == "render":
                guide = _read_frames(s / "guidance.mp4", num_frames)
                if guide.shape != video.shape:
                    raise InputError(
                        f"sample {s.name}: guidance.mp4 {guide.shape[:3]} and video.mp4 {video.shape[:3]} "
                        "differ in frames or size"
                    )
            if height is not None and width is not None:
                video = crop_resize(video, height, width)
            if guidance_source == "render":
                guide = guide[idx]
                if height is not None and width is not None:
                    guide = crop_resize(guide, height, width)
            else:
                guide = inpainting_guidance(
                    video[idx], guidance_source, s.name, seed, mask_ratio, mask_cell, grid_cell
                )
            if size is None:
                size = video.shape[1:3]
                if size[0] % 16 or size[1] % 16:
                    raise InputError(
                        f"sample {s.name}: frame size {size[1]}x{size[0]} is not a multiple of 16"
                    )
            elif video.shape[1:3] != size:
                raise InputError(f"sample {s.name}: frame size {video.shape[1:3]} differs from {size}")
            posterior = encode_video_posterior(vae, frames_to_tensor(video)[None])[0]
            g = encode_guidance(vae, frames_to_tensor(guide)[None], encoding=guidance_encoding)[0]
            caption = (s / "caption.txt").read_text().strip()
            emb = _embed(tok, te, caption, max_len)
            save_file(
                {
                    "posterior": posterior.to(storage_dtype).cpu().contiguous(),
                    "guidance": g.to(storage_dtype).cpu().contiguous(),
                    "prompt_embeds": emb.to(storage_dtype).contiguous(),
                },
                str(tmp / "samples" / f"{s.name}.safetensors"),
            )
            entries.append(dict(name=s.name, caption=caption, file=f"samples/{s.name}.safetensors"))
            logger.info("cached %s (%d frames -> %d latent frames)", s.name, num_frames, posterior.shape[0])
        save_file(
            {"prompt_embeds": _embed(tok, te, "", max_len).to(storage_dtype).contiguous()},
            str(tmp / "empty_prompt.safetensors"),
        )
        manifest = dict(
            format=CACHE_FORMAT,
            version=_CACHE_VERSION,
            settings=settings,
            height=int(size[0]),
            width=int(size[1]),
            latent_frames=int(len(idx)),
            latent_channels=int(vae.config.latent_channels),
            scaling_factor=float(vae.config.scaling_factor),
            max_text_seq_length=int(max_len),
            samples=entries,
        )
        (tmp / "manifest.json").write_text(json.dumps(manifest, indent=2) + "\n")
    return out_dir


def read_manifest(cache_dir: str | Path) -> dict:
    """``manifest.json`` of a latent cache, checked: format, sizes, and sample entries that stay in the cache.

    A sample's ``file`` is a path relative to the cache; one that leaves it (``..``, absolute, a link out) is
    refused, as is any malformed manifest, with a one-line :class:`InputError`.
    """
    root = Path(cache_dir)
    f = root / "manifest.json"
    if not f.is_file():
        raise InputError(f"{root} is no latent cache (no manifest.json): run prepare_dataset first")
    try:
        m = json.loads(f.read_text())
    except (ValueError, OSError) as e:
        raise InputError(f"{f}: not readable JSON ({e})") from None
    if not isinstance(m, dict) or m.get("format") != CACHE_FORMAT or m.get("version") != _CACHE_VERSION:
        raise InputError(f"{f}: not a {CACHE_FORMAT} v{_CACHE_VERSION} manifest")
    s = m.get("settings")
    ints = ("height", "width", "latent_frames", "latent_channels", "max_text_seq_length")
    if (
        not isinstance(s, dict)
        or not all(k in s for k in ("num_frames", "guidance_source", "guidance_encoding"))
        or not all(isinstance(m.get(k), int) and not isinstance(m.get(k), bool) for k in ints)
        or not isinstance(m.get("scaling_factor"), int | float)
        or not isinstance(m.get("samples"), list)
    ):
        raise InputError(f"{f}: malformed manifest (settings, sizes or samples missing or of the wrong type)")
    for e in m["samples"]:
        if (
            not isinstance(e, dict)
            or not isinstance(e.get("name"), str)
            or not isinstance(e.get("file"), str)
        ):
            raise InputError(f"{f}: malformed sample entry {e!r}")
        inside(root, e["file"], f"{f} sample {e['name']!r}")
    return m


@dataclass
class _CacheInfo:
    root: Path
    manifest: dict


class CachedGuidanceDataset(torch.utils.data.Dataset):
    """Samples of a :func:`prepare_dataset` cache: dicts of posterior, guidance, prompt_embeds, index."""

    def __init__(self, cache_dir: str | Path):
        from safetensors.torch import load_file

        root = Path(cache_dir)
        manifest = read_manifest(root)
        self.info = _CacheInfo(root, manifest)
        self.samples = manifest["samples"]
        self._files = [
            inside(root, e["file"], f"{root / 'manifest.json'} sample {e['name']!r}") for e in self.samples
        ]
        missing = [str(f) for f in self._files + [root / "empty_prompt.safetensors"] if not f.is_file()]
        if missing:
            raise InputError(f"latent cache {root} lacks {len(missing)} file(s), e.g. {missing[0]}")
        try:
            self.empty_prompt_embeds = load_file(str(root / "empty_prompt.safetensors"))["prompt_embeds"]
        except Exception as e:  # noqa: BLE001 - a damaged file, whatever the safetensors error
            raise InputError(
                f"{root / 'empty_prompt.safetensors'}: unreadable ({' '.join(str(e).split())})"
            ) from None

    @property
    def manifest(self) -> dict:
        return self.info.manifest

    def __len__(self) -> int:
        return len(self.samples)

    def __getitem__(self, i: int) -> dict:
        from safetensors.torch import load_file

        d = load_file(str(self._files[i]))
        d["index"] = torch.tensor(i)
        return d


class EpochSampler(torch.utils.data.Sampler):
    """A permutation of range(n) drawn from (seed, epoch): the data order is a pure function of the epoch,
    so a resumed run can skip to its position. Set ``.epoch`` before iterating."""

    def __init__(self, n: int, seed: int):
        self.n, self.seed, self.epoch = n, seed, 0

    def __iter__(self):
        g = torch.Generator().manual_seed(self.seed * 100_003 + self.epoch)
        return iter(torch.randperm(self.n, generator=g).tolist())

    def __len__(self) -> int:
        return self.n


# ---------------------------------------------------------------------------------------------- toy data
_COLORS = {"red": (220, 40, 40), "green": (40, 200, 60), "blue": (40, 70, 220), "white": (235, 235, 235)}


def write_synthetic_pairs(
    out_dir: str | Path, n: int = 8, height: int = 32, width: int = 32, num_frames: int = 9, seed: int = 0
) -> Path:
    """A toy set in the input layout: a coloured square sliding over a two-colour gradient.

    The "guidance" is the clip with persistent black holes (where a render of a moved camera would see
    nothing) and a little noise, so a model has something to undo. For the ``tiny-cpu`` preset.
    """
    rng = np.random.default_rng(seed)
    out_dir = Path(out_dir)
    names = list(_COLORS)
    yy, xx = np.mgrid[0:height, 0:width].astype(np.float32)
    with atomic_dir(out_dir) as tmp:
        for k in range(n):
            c0, c1, cs = (
                np.array(_COLORS[names[j]], np.float32) for j in rng.choice(len(names), 3, replace=False)
            )
            bg = c0 * (xx / width)[..., None] + c1 * (1 - xx / width)[..., None]
            side = max(4, height // 4)
            y, x = rng.uniform(0, height - side), rng.uniform(0, width - side)
            vy, vx = rng.uniform(-1.5, 1.5, size=2)
            video = np.empty((num_frames, height, width, 3), np.uint8)
            for t in range(num_frames):
                f = bg.copy()
                yt, xt = np.clip(y + vy * t, 0, height - side), np.clip(x + vx * t, 0, width - side)
                inside = (yy >= yt) & (yy < yt + side) & (xx >= xt) & (xx < xt + side)
                f[inside] = cs
                video[t] = np.clip(f, 0, 255).astype(np.uint8)
            holes = cell_mask(height, width, max(2, height // 8), 0.25, rng)
            guide = video.astype(np.float32) + rng.normal(0, 8, video.shape)
            guide[:, holes] = 0
            guide = np.clip(guide, 0, 255).astype(np.uint8)
            d = tmp / f"clip{k:03d}"
            d.mkdir()
            write_video(d / "video.mp4", video, fps=8, crf=0)
            write_video(d / "guidance.mp4", guide, fps=8, crf=0)
            direction = "right" if vx > 0 else "left"
            color = [nm for nm in names if np.array_equal(np.array(_COLORS[nm], np.float32), cs)][0]
            (d / "caption.txt").write_text(f"a {color} square moving {direction} slowly\n")
    return out_dir
