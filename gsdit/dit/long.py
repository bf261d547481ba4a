"""Long videos: GS-DiT over clips longer than one window, in overlapping windows over one guidance video.

The guidance of every frame is rendered once from the one pseudo 4D Gaussian field (``gsdit generate`` does
that before GS-DiT runs); GS-DiT then runs on windows of W = 8k+1 frames (the model's native frame count,
e.g. 49) that overlap by at least O = 4m+1 frames, and the windows are composited into one video.

Latent frame structure. CogVideoX's causal VAE encodes a clip of 4k+1 frames into k+1 latent frames:
latent 0 is frame 0 alone, latent j ≥ 1 is frames 4j−3 … 4j, and guidance latent j is the render of frame
4j. So that every window sees the clip on the same grid, every window starts on a multiple of 4 (window
starts s ≡ 0 mod 4, ends s + W − 1 ≡ 0 mod 4); then its guidance frames are the clip's frames 0, 4, 8, … —
the very frames one long window would use — and two windows overlap in L ≡ 1 (mod 4) frames, i.e. a whole
number (L − 1)/4 + 1 of latent frames of the later window. A window's latent 0 is an *image* latent (one
frame), which has no counterpart in the earlier window's latent sequence (there that frame is the last of
a 4-frame group), so latents are never copied across windows: the known overlap is re-encoded from pixels.
The same grid serves a VAE that compresses time ×2 (latent j ≥ 1 is frames 2j−1, 2j): multiples of 4 frames
are multiples of 2, window latent j is clip latent s/2 + j, and the overlap is (L − 1)/2 + 1 latent frames.

Schedule (:func:`plan_windows`). A clip of N frames is first padded at its end by repeating the last
guidance frame: to the next 8k+1 when N ≤ W (then one window of that length, as a short clip always ran),
else to the next 4k+1 (≤ 3 frames). Then n = ⌈(N' − O) / (W − O)⌉ windows are spread evenly on the
4-frame grid from frame 0 to N' − W: every overlap is ≥ O frames and ≡ 1 mod 4, every frame is covered,
and the last window ends exactly at the (padded) clip's end. The generated padding is dropped.

Modes.

* ``condition`` (default): windows run in order; window k+1's known start — the frames it shares with the
  video composited so far, L frames — is encoded by the VAE as a clip of its own (by causality exactly the
  first (L − 1)/4 + 1 latent frames of any clip starting with those frames) and inpainted in latent space at
  every denoising step (the prefix of :class:`~gsdit.dit.pipeline.GSDiTPipeline`: the known latents noised
  to the current timestep with the window's own initial noise, RePaint / SDEdit style; the clean latents
  after the last step). The transformer's full attention makes the new frames continue the known ones.
* ``blend``: windows are generated independently (same field, same seed stream) and only cross-faded.

In both modes the initial noise z_T is drawn once for the whole clip's latent grid and each window takes
its slice (window latent j ↔ clip latent s/4 + j), so overlapping windows start from the same noise; and
the overlap frames are cross-faded in pixel space with linear weights: frame j of an L-frame overlap takes
(j + 1)/(L + 1) of the new window and the rest of the video composited so far. A clip that fits one window
runs exactly the single-window call (same generator, bit for bit).
"""

from __future__ import annotations

import logging
import math
import numbers
from dataclasses import dataclass, field

import numpy as np
import torch

from gsdit.dit.guidance import frames_to_tensor
from gsdit.dit.model import temporal_padding
from gsdit.errors import InputError

__all__ = [
    "LONG_MODES",
    "WindowPlan",
    "WindowRecord",
    "LongVideo",
    "native_window",
    "default_overlap",
    "check_long_options",
    "resolve_long_options",
    "plan_windows",
    "crossfade_weights",
    "composite_window",
    "generate_video",
]

LONG_MODES = ("condition", "blend")

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class WindowPlan:
    """Where the windows of a clip lie. Frames are indices into the padded clip (0 … padded_frames − 1)."""

    num_frames: int  # N, frames of the clip (and of the output)
    padded_frames: int  # N' >= N: the guidance is padded to this by repeating its last frame
    window: int  # W, frames per window (8k+1); the one window's length when N' <= W
    overlap: int  # O, the least overlap of consecutive windows (4m+1)
    starts: tuple[int, ...]  # first frame of each window, multiples of 4, increasing

    @property
    def windows(self) -> list[tuple[int, int]]:
        """[start, stop) of each window (stop exclusive)."""
        length = min(self.window, self.padded_frames)
        return [(s, s + length) for s in self.starts]

    @property
    def overlaps(self) -> list[int]:
        """Frames window k shares with window k − 1, for k = 1 … n − 1."""
        w = self.windows
        return [w[k - 1][1] - w[k][0] for k in range(1, len(w))]


@dataclass
class WindowRecord:
    """What one window did: its frames [start, stop), the frames it was conditioned on, its latents."""

    start: int
    stop: int
    known_frames: int  # frames shared with the video composited before it (0 for the first)
    conditioned: bool  # whether those frames were inpainted as a latent prefix (mode "condition")
    latents: torch.Tensor | None = None  # [1, T, C, h, w] final latents (keep_latents=True), CPU
    prefix_latents: torch.Tensor | None = None  # [1, P, C, h, w] the known prefix, CPU


@dataclass
class LongVideo:
    """Generated frames [N, H, W, 3] uint8, the window plan and one record per window."""

    frames: np.ndarray
    plan: WindowPlan
    records: list[WindowRecord] = field(default_factory=list)


def _is_int(v) -> bool:
    return isinstance(v, numbers.Integral) and not isinstance(v, bool)


def native_window(transformer_config) -> int:
    """The model's native frame count: ``sample_frames`` of the transformer config (49 for CogVideoX-2b,
    81 for 1.5; training records its clip length there), rounded down to 8k+1 (at least 9)."""
    frames = int(getattr(transformer_config, "sample_frames", 49) or 49)
    return max(9, 8 * ((frames - 1) // 8) + 1)


def default_overlap(window: int) -> int:
    """About a quarter of the window on the latent grid: 4·round((W − 1)/16) + 1 (13 for 49, 21 for 81,
    5 for 17, 1 for 9)."""
    return 4 * int(math.floor((window - 1) / 16 + 0.5)) + 1


def check_long_options(window: int | None, overlap: int | None, mode: str) -> None:
    """``--window`` (8k+1 ≥ 9 or None), ``--overlap`` (4m+1 or None, below the window) and ``--long-mode``,
    before anything is loaded (an :class:`InputError` naming the option)."""
    if mode not in LONG_MODES:
        raise InputError(f"--long-mode must be one of {', '.join(LONG_MODES)}, got {mode!r}")
    if window is not None and (not _is_int(window) or window < 9 or (window - 1) % 8):
        near = max(9, 8 * round((window - 1) / 8) + 1) if _is_int(window) else 49
        raise InputError(
            f"--window must be 8k+1 frames, at least 9 (9, 17, ..., 49), got {window!r}: try {near}"
        )
    if overlap is not None and (not _is_int(overlap) or overlap < 1 or (overlap - 1) % 4):
        near = max(1, 4 * round((overlap - 1) / 4) + 1) if _is_int(overlap) else 13
        raise InputError(
            f"--overlap must be 4m+1 frames (1, 5, 9, 13, ...: whole latent frames), got {overlap!r}: "
            f"try {near}"
        )
    if window is not None and overlap is not None:
        resolve_long_options(window, overlap, mode, native=window)


def resolve_long_options(window: int | None, overlap: int | None, mode: str, native: int) -> tuple[int, int]:
    """(W, O) with the defaults filled in (W = ``native``, O = :func:`default_overlap`); the overlap must
    leave the windows at least 4 frames (one latent frame) of progress."""
    check_long_options(window, None, mode)
    check_long_options(None, overlap, mode)
    w = native if window is None else window
    o = default_overlap(w) if overlap is None else overlap
    if o > w - 4:
        src = "--window" if window is not None else "the model's native window"
        raise InputError(
            f"--overlap {o} must be at most {w - 4} frames for {src} of {w} frames "
            "(each window needs at least 4 new frames)"
        )
    return w, o


def plan_windows(num_frames: int, window: int, overlap: int) -> WindowPlan:
    """The windows of an N-frame clip (module docstring): padding, count, evenly spread starts."""
    if not _is_int(num_frames) or num_frames < 1:
        raise InputError(f"a clip needs at least 1 frame, got {num_frames!r}")
    check_long_options(window, overlap, "condition")
    n = int(num_frames)
    if n <= window:
        padded = 8 * math.ceil((n - 1) / 8) + 1
        return WindowPlan(n, padded, window, overlap, (0,))
    padded = 4 * math.ceil((n - 1) / 4) + 1
    count = math.ceil((padded - overlap) / (window - overlap))
    span = (padded - window) // 4  # latent frames from the first start to the last
    starts = tuple(4 * ((k * span) // (count - 1)) for k in range(count))
    return WindowPlan(n, padded, window, overlap, starts)


def crossfade_weights(length: int) -> np.ndarray:
    """Weights of the new window over an overlap of ``length`` frames: (j + 1)/(length + 1), j = 0 …"""
    return (np.arange(length, dtype=np.float32) + 1.0) / np.float32(length + 1)


def composite_window(canvas: np.ndarray, filled: int, frames: np.ndarray, start: int) -> int:
    """Cross-fade ``frames`` [F, H, W, 3] (float) into ``canvas`` at ``start``; frames [0, filled) of the
    canvas hold the video so far. Returns the new ``filled`` (start + F). In place."""
    stop = start + len(frames)
    if start > filled or stop < filled:
        raise ValueError(f"window [{start}, {stop}) does not continue the video so far (frames 0..{filled})")
    shared = filled - start
    if shared:
        w = crossfade_weights(shared)[:, None, None, None]
        canvas[start:filled] = (1.0 - w) * canvas[start:filled] + w * frames[:shared]
    canvas[filled:stop] = frames[shared:]
    return stop


def _single_window(pipe, video: np.ndarray, generator, **sampling) -> np.ndarray:
    """The one-window call (the only one before long videos): uint8 frames [F, H, W, 3]."""
    frames = pipe(video, generator=generator, output_type="np", **sampling).frames[0]
    return (np.clip(frames, 0.0, 1.0) * 255.0).round().astype(np.uint8)


def _pad_end(video: np.ndarray, frames: int) -> np.ndarray:
    if frames == len(video):
        return video
    return np.concatenate([video, np.repeat(video[-1:], frames - len(video), axis=0)])


@torch.no_grad()
def generate_video(
    pipe,  # GSDiTPipeline
    guidance: np.ndarray,  # [N, H, W, 3] uint8: the render of the field at every frame
    seed: int = 0,
    window: int | None = None,
    overlap: int | None = None,
    mode: str = "condition",
    prompt: str | None = None,
    negative_prompt: str | None = None,
    num_inference_steps: int = 50,
    guidance_scale: float = 6.0,
    keep_latents: bool = False,
) -> LongVideo:  # frames [N, H, W, 3] uint8
    """GS-DiT on a clip of any length N ≥ 1 (module docstring); deterministic in ``seed``.

    window: frames per window (default: :func:`native_window` of the transformer); overlap: least overlap
    (default: :func:`default_overlap`); mode: ``condition`` or ``blend``. ``keep_latents`` keeps each window's
    final and prefix latents in the records (for inspection and tests).
    """
    native = native_window(pipe.transformer.config)
    w, o = resolve_long_options(window, overlap, mode, native)
    if w > native:
        logger.warning("window of %d frames is longer than the model's native %d frames", w, native)
    plan = plan_windows(len(guidance), w, o)
    video = _pad_end(guidance, plan.padded_frames)
    gen = torch.Generator().manual_seed(seed)
    sampling = dict(num_inference_steps=num_inference_steps, guidance_scale=guidance_scale)
    if len(plan.starts) == 1:
        frames = _single_window(pipe, video, gen, prompt=prompt, negative_prompt=negative_prompt, **sampling)
        record = WindowRecord(0, plan.padded_frames, 0, False)
        return LongVideo(frames[: plan.num_frames], plan, [record])

    # One noise for the clip's latent grid; window latent j is clip latent start/r + j (r: the VAE's
    # temporal factor, 4 or 2; window starts are multiples of 4 frames, so of r too).
    vae_s, r = pipe.vae_scale_factor_spatial, pipe.vae_scale_factor_temporal
    lat_c = pipe.transformer.config.out_channels
    h, wd = video.shape[1] // vae_s, video.shape[2] // vae_s
    noise = torch.randn((1, (plan.padded_frames - 1) // r + 1, lat_c, h, wd), generator=gen)
    t_win = (w - 1) // r + 1
    do_cfg = guidance_scale > 1.0
    pos, neg = pipe.encode_prompt(
        prompt, 1, do_cfg, negative_prompt, max_sequence_length=pipe.transformer.config.max_text_seq_length
    )
    n_pad = temporal_padding(pipe.transformer.config, t_win)
    canvas = np.zeros(video.shape, np.float32)
    filled, records = 0, []
    for s, e in plan.windows:
        a = s // r
        z_t = noise[:, a : a + t_win]
        if n_pad:  # CogVideoX 1.5: the extra leading noise frames, dropped at decoding
            z_t = torch.cat([torch.randn((1, n_pad, *z_t.shape[2:]), generator=gen), z_t], dim=1)
        known = filled - s
        prefix = None
        if mode == "condition" and known > 0:
            prefix = pipe.encode_video(frames_to_tensor(np.clip(canvas[s:filled], 0.0, 1.0))[None])
        lat = pipe(
            video[s:e],
            prompt_embeds=pos,
            negative_prompt_embeds=neg,
            generator=gen,
            output_type="latent",
            latents=z_t,
            prefix_latents=prefix,
            **sampling,
        ).frames
        frames = pipe.video_processor.postprocess_video(pipe.decode_latents(lat), output_type="np")[0]
        filled = composite_window(canvas, filled, frames.astype(np.float32), s)
        rec = WindowRecord(s, e, known, prefix is not None)
        if keep_latents:
            rec.latents = lat.detach().cpu()
            rec.prefix_latents = None if prefix is None else prefix.detach().cpu()
        records.append(rec)
    pipe.maybe_free_model_hooks()
    out = (np.clip(canvas[: plan.num_frames], 0.0, 1.0) * 255.0).round().astype(np.uint8)
    return LongVideo(out, plan, records)
