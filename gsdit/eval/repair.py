"""Evaluation of repair: GS-DiT against its raw guidance and a classical inpainting, on held-out scenes.

For each held-out synthetic scene (:func:`gsdit.eval.videos.synth_seeds`, seeds 0..999 never trained on;
:func:`gsdit.synth.dataset.sequence_scene` at the DiT's size and frame count) and each arcball direction
(``arcball:DIR:30``, the 8 of the paper or a subset), exactly as the field-only novel-view protocol of
:mod:`gsdit.eval.novel_view` builds and renders it:

1. **guidance** — the pseudo 4D Gaussian field rendered along the arcball, as the uint8 video GS-DiT reads;
   its coverage mask is alpha ≥ 0.5, the *holes* are the rest;
2. **telea** — that guidance inpainted frame by frame with OpenCV's Telea method
   (``cv2.inpaint(frame, holes, TELEA_RADIUS, cv2.INPAINT_TELEA)``: the holes are filled from the covered
   pixels within a radius of :data:`TELEA_RADIUS` px of the hole front; covered pixels are left as they are);
3. **generated** — GS-DiT's video from the guidance (:func:`gsdit.dit.generate.generate_from_guidance`, one
   pipeline loaded once; run (scene s, direction d) uses the generator seed ``seed + 8·s + index(d)``, so a
   subset of directions reproduces the full run). Left out with ``dit=None`` (a baseline-only run);
4. **kept** — that same video with the guidance's covered pixels pasted back
   (:func:`gsdit.dit.composite.keep_covered`, what ``gsdit generate --keep-covered`` writes; no second
   generation).

Each video is scored against the exact ground-truth novel view (``render_scene`` at camera
c2w_src(t) · offset(t), time t) frame by frame: PSNR and SSIM over all pixels, covered pixels and hole pixels
(:func:`gsdit.eval.novel_view._frame_scores`: masked SSIM averages the full-image SSIM map over the mask,
5-px border excluded), averaged over frames (frames without such pixels skipped) and over runs; PSNR also
pooled over all pixels of a region of a run (one MSE per run). The paper's last-frame protocol compares
each method's last frame (the arcball is back at the source camera) with the original last frame. The
report (:class:`gsdit.eval.repair_report.RepairReport`) holds the mean, pooled, last-frame, per-direction
and per-frame scores, the acceptance deltas over the guidance of GS-DiT and of GS-DiT with the covered
pixels kept, and a contact sheet (guidance | Telea | generated | covered kept | ground truth).

The DiT's native size and frame count are its transformer config's ``sample_height`` / ``sample_width``
(latent, × the VAE's spatial factor) and ``sample_frames``; ``size`` / ``frames`` override them (and are
required without a DiT). Every option is checked before a scene is rendered or a weight is loaded.
"""

from __future__ import annotations

import json
import numbers
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from gsdit.camera import ARCBALL_DIRECTIONS, arcball
from gsdit.dit.checks import (
    check_device,
    check_frames,
    check_sampling,
    check_size,
    native_shape,
    resolve_dit_source,
)
from gsdit.dit.composite import keep_covered
from gsdit.dit.pairs import _synth_caption
from gsdit.errors import InputError
from gsdit.eval.image import psnr
from gsdit.eval.novel_view import (
    COVERAGE_THRESHOLD,
    _check_options,
    _frame_scores,
    _lpips_or_reason,
    _synth_field,
    _unavailable,
)
from gsdit.eval.repair_report import METHODS, RepairReport, nan_mean
from gsdit.eval.videos import MAX_SYNTH_PIXELS, MIN_SYNTH_FRAMES, MIN_SYNTH_SIZE, synth_seeds
from gsdit.field import render_field
from gsdit.field.multi import parse_references
from gsdit.io.contact_sheet import contact_sheet
from gsdit.synth.dataset import sequence_scene
from gsdit.synth.raycast import render_scene

__all__ = [
    "TELEA_RADIUS",
    "RepairPlan",
    "parse_directions",
    "native_shape",
    "check_repair_options",
    "telea_inpaint",
    "frame_scores",
    "score_video",
    "eval_repair",
    "contact_sheet_rows",
]

TELEA_RADIUS = 3
"""Telea's inpainting radius in pixels (OpenCV's ``inpaintRadius``): how far from the hole front the known
pixels are that fill each hole pixel. 3 px is the value of OpenCV's own examples; at 64×96 it is ~5 % of
the height."""

_KEYS = {
    "psnr": "psnr_all",
    "psnr_covered": "psnr_covered",
    "psnr_uncovered": "psnr_hole",
    "ssim": "ssim_all",
    "ssim_covered": "ssim_covered",
    "ssim_uncovered": "ssim_hole",
}
"""novel_view's score names → this report's (uncovered = hole)."""
DTYPES = ("float32", "bfloat16", "float16")
OFFLOAD_MODES = ("none", "model", "sequential")  # as gsdit.dit.generate (not imported: torch-free checks)
_VAE_SCALE = 8  # CogVideoX's VAE: ×8 spatial (when a checkpoint has no VAE config to read it from)


@dataclass(frozen=True)
class RepairPlan:
    """What :func:`check_repair_options` settled: the DiT source (None: baseline only) and the videos."""

    source: str | None
    seeds: tuple[int, ...]
    directions: tuple[str, ...]
    frames: int | None  # None: the DiT's native count, read once it is loaded (a hub id)
    size: tuple[int, int] | None  # (H, W); None as for frames
    native: bool  # shape read from the checkpoint (not --size / --frames)


def parse_directions(directions: str | list[str] | tuple[str, ...] | None) -> tuple[str, ...]:
    """``None`` / ``"all"`` → the 8 arcball directions; ``"left,up"`` (or a list) → that subset, in order."""
    if directions is None or directions == "all":
        return ARCBALL_DIRECTIONS
    items = directions.split(",") if isinstance(directions, str) else list(directions)
    items = [str(d).strip() for d in items]
    bad = [d for d in items if d not in ARCBALL_DIRECTIONS]
    if not items or bad or len(set(items)) != len(items):
        raise InputError(
            f"--directions must be 'all' or distinct names from {', '.join(ARCBALL_DIRECTIONS)}, got "
            f"{directions!r}"
        )
    return tuple(items)


def _read_json(path: Path) -> dict[str, Any] | None:
    try:
        return json.loads(path.read_text()) if path.is_file() else None
    except (OSError, ValueError) as e:
        raise InputError(f"{path}: cannot read it as JSON ({e})") from None


def _local_native(source: str) -> tuple[int, int, int] | None:
    """The native shape from a local checkpoint's ``transformer/config.json`` (None: not readable here)."""
    p = Path(source)
    tr = _read_json(p / "transformer" / "config.json")
    if tr is None:
        return None
    meta = _read_json(p / "gsdit.json") or {}
    vae_dirs = [p / "vae"] + ([Path(meta["base_model"]) / "vae"] if meta.get("base_model") else [])
    vae = next((c for c in (_read_json(d / "config.json") for d in vae_dirs) if c), None)
    scale = 2 ** (len(vae["block_out_channels"]) - 1) if vae and "block_out_channels" in vae else _VAE_SCALE
    return native_shape(tr, scale)


def _check_shape(frames: int, size: tuple[int, int], native: bool) -> None:
    hint = " (the DiT's native value: pass --frames / --size)" if native else ""
    check_frames(frames, "--frames" + hint)
    check_size(int(size[0]), int(size[1]), "--size" + hint)
    if frames * size[0] * size[1] > MAX_SYNTH_PIXELS:
        raise InputError(
            f"--frames {frames} × --size {size[0]}x{size[1]} is over {MAX_SYNTH_PIXELS} pixels for one "
            "synthetic video (held in memory); use fewer frames or a smaller size"
        )


def check_repair_options(
    dit: str | None,
    num_videos: int | None = None,
    directions: str | list[str] | None = None,
    degrees: float = 30.0,
    field: str = "depth",
    tracks_method: str = "gt",
    references: str | None = None,
    size: tuple[int, int] | None = None,
    frames: int | None = None,
    steps: int = 50,
    guidance_scale: float = 6.0,
    seed: int = 0,
    device: str | None = None,
    backend: str = "auto",
    telea_radius: int = TELEA_RADIUS,
    dtype: str | None = None,
    offload: str = "none",
) -> RepairPlan:
    """Every option of :func:`eval_repair` before any work; ``dit`` None means a baseline-only run."""
    if isinstance(telea_radius, bool) or not isinstance(telea_radius, numbers.Integral) or telea_radius < 1:
        raise InputError(f"--telea-radius must be a whole number of pixels >= 1, got {telea_radius!r}")
    if isinstance(seed, bool) or not isinstance(seed, numbers.Integral) or seed < 0:
        raise InputError(f"--seed must be an integer >= 0, got {seed!r}")
    dirs = parse_directions(directions)
    seeds = synth_seeds(num_videos)
    source, shape, native = None, None, False
    if dit is None:
        if size is None or frames is None:
            raise InputError("--dit none (guidance and Telea only) needs --size HxW and --frames N")
    else:
        check_sampling(steps, guidance_scale)
        dev = check_device(device)
        if dtype is not None and dtype not in DTYPES:
            raise InputError(f"--dtype must be one of {', '.join(DTYPES)}, got {dtype!r}")
        if offload not in OFFLOAD_MODES:
            raise InputError(f"--offload must be one of {', '.join(OFFLOAD_MODES)}, got {offload!r}")
        if offload != "none" and dev.type != "cuda":
            raise InputError(f"--offload {offload} needs a CUDA device, got {dev}")
        source = resolve_dit_source(dit, "--dit")
        if size is None or frames is None:
            shape = _local_native(source)
            native = True  # (part of) the shape comes from the checkpoint
    if shape is not None or size is not None:
        T = frames if frames is not None else shape[0]
        hw = tuple(size) if size is not None else shape[1:]
        _check_shape(T, hw, native)
        size, frames = hw, T
    # the field options as the field-only protocol checks them (its square shape check is replaced above);
    # --references frames against the frame count once it is known (after loading, for a hub id)
    _check_options(
        "synth", None, num_videos, field, tracks_method, degrees, 1, None, backend,
        frames or MIN_SYNTH_FRAMES, MIN_SYNTH_SIZE, references if frames is not None else None,
    )  # fmt: skip
    if references is not None and frames is None:
        parse_references(references, 1 << 30)
    return RepairPlan(source, seeds, dirs, frames, size, native)


def telea_inpaint(
    video: np.ndarray,  # [T, H, W, 3] uint8
    holes: np.ndarray,  # [T, H, W] bool: pixels to fill
    radius: int = TELEA_RADIUS,
) -> np.ndarray:  # [T, H, W, 3] uint8; equal to ``video`` outside the holes
    """Each frame inpainted with OpenCV's Telea method over its holes (frames without holes are copied)."""
    out = video.copy()
    for t in range(video.shape[0]):
        if holes[t].any():
            mask = holes[t].astype(np.uint8) * 255
            out[t] = cv2.inpaint(np.ascontiguousarray(video[t]), mask, float(radius), cv2.INPAINT_TELEA)
    return out


def _float(video: np.ndarray) -> np.ndarray:
    return video.astype(np.float32) / 255.0 if video.dtype == np.uint8 else video.astype(np.float32)


def frame_scores(image: np.ndarray, truth: np.ndarray, alpha: np.ndarray) -> dict[str, float]:
    """PSNR / SSIM of one frame [H, W, 3] (float in [0, 1]) over all, covered (alpha ≥ 0.5) and hole pixels.

    Keys ``psnr_all``, ``psnr_covered``, ``psnr_hole``, ``ssim_all``, ``ssim_covered``, ``ssim_hole``; NaN
    where the region is empty, inf PSNR where the image equals the truth there."""
    s = _frame_scores(image, truth, alpha)
    return {new: s[old] for old, new in _KEYS.items()}


def score_video(
    video: np.ndarray,  # [T, H, W, 3] uint8 or float in [0, 1]
    truth: np.ndarray,  # [T, H, W, 3] the ground-truth novel view
    alpha: np.ndarray,  # [T, H, W] the guidance's coverage
    original_last: np.ndarray,  # [H, W, 3] the source video's last frame
    lpips: bool = True,
) -> dict[str, Any]:
    """One method's scores on one run (module docstring): ``per_frame`` {score: [T]} of :func:`frame_scores`,
    ``mean_over_frames``, ``pooled`` (PSNR of the MSE over every pixel of the region in the run),
    ``last_frame`` (against ``original_last``; PSNR / SSIM per region and ``lpips``: a number, or None when
    unavailable) and ``lpips_reason``."""
    v, gt, orig = _float(video), _float(truth), _float(original_last)
    T, H, W, _ = v.shape
    frames = [frame_scores(v[t], gt[t], alpha[t]) for t in range(T)]
    per_frame = {k: [f[k] for f in frames] for k in frames[0]}
    covered = (alpha >= COVERAGE_THRESHOLD).reshape(T * H, W)
    flat_v, flat_gt = v.reshape(T * H, W, 3), gt.reshape(T * H, W, 3)
    pooled = {
        "psnr_all": psnr(flat_v, flat_gt),
        "psnr_covered": psnr(flat_v, flat_gt, covered) if covered.any() else float("nan"),
        "psnr_hole": psnr(flat_v, flat_gt, ~covered) if (~covered).any() else float("nan"),
    }
    last = frame_scores(v[-1], orig, alpha[-1])
    lp, reason = _lpips_or_reason(v[-1], orig) if lpips else (None, "not computed")
    return {
        "mean_over_frames": {k: nan_mean(values) for k, values in per_frame.items()},
        "pooled": pooled,
        "last_frame": {**last, "lpips": lp},
        "lpips_reason": reason,
        "per_frame": per_frame,
    }


def _load(plan: RepairPlan, device, dtype, offload, references):
    from gsdit.dit.generate import load_pipeline  # torch + diffusers: only when a DiT is evaluated

    pipe = load_pipeline(plan.source, device=device, dtype=dtype, offload=offload)
    T, H, W = native_shape(dict(pipe.transformer.config), pipe.vae_scale_factor_spatial)
    frames = plan.frames if plan.frames is not None else T
    size = plan.size if plan.size is not None else (H, W)
    _check_shape(frames, size, plan.size is None)
    if references is not None:
        parse_references(references, frames)
    return pipe, frames, size


def eval_repair(
    dit: str | Path | None,
    num_videos: int | None = None,
    directions: str | list[str] | None = None,
    degrees: float = 30.0,
    field: str = "depth",
    tracks_method: str = "gt",
    references: str | None = None,
    size: tuple[int, int] | None = None,
    frames: int | None = None,
    steps: int = 50,
    guidance_scale: float = 6.0,
    seed: int = 0,
    prompt: str | None = None,
    device: str | None = None,
    dtype: str | None = None,
    offload: str = "none",
    backend: str = "auto",
    telea_radius: int = TELEA_RADIUS,
    sheet_runs: int = 3,
    progress: Any | None = None,
) -> RepairReport:
    """Guidance, Telea and GS-DiT (``dit``; None: the first two only) against the ground-truth novel views
    of held-out synthetic scenes (module docstring). ``prompt`` None: each scene's caption, written as the
    synthetic training pairs' (:mod:`gsdit.dit.pairs`); ``size`` is (H, W). The contact sheet shows the
    first direction of the first ``sheet_runs`` scenes (or the first directions of a single scene)."""
    t0 = time.perf_counter()
    plan = check_repair_options(
        None if dit is None else str(dit), num_videos, directions, degrees, field, tracks_method,
        references, size, frames, steps, guidance_scale, seed, device, backend, telea_radius, dtype, offload,
    )  # fmt: skip
    pipe, T, size = None, plan.frames, plan.size
    if plan.source is not None:
        pipe, T, size = _load(plan, device, dtype, offload, references)
    H, W = size
    methods = METHODS if pipe is not None else METHODS[:2]
    total = len(plan.seeds) * len(plan.directions)
    task = progress.add_task("repair (synth)", total=total) if progress is not None else None
    runs: list[dict[str, Any]] = []
    sheet: list[tuple[str, dict[str, np.ndarray]]] = []
    timing = dict.fromkeys(("field_and_truth", "telea", "generate", "scoring") if pipe else
                           ("field_and_truth", "telea", "scoring"), 0.0)  # fmt: skip
    for scene_seed in plan.seeds:
        t = time.perf_counter()
        scene, _ = sequence_scene(int(scene_seed), T, H, W)
        src = render_scene(scene)
        K = src.K[0]
        fld, refs = _synth_field(field, tracks_method, src, scene, K, references)
        text = _synth_caption(scene) if prompt is None else prompt
        timing["field_and_truth"] += time.perf_counter() - t
        for direction in plan.directions:
            t = time.perf_counter()
            traj = arcball(direction, T, degrees)
            out = render_field(fld, traj, backend=backend)
            cams = src.c2w @ traj.c2w  # the new camera in the world: c2w_src(t) · offset(t)
            truth = render_scene(scene, c2w=cams, K=K, times=np.arange(T, dtype=np.float64)).rgb
            videos = {"guidance": out.rgb_uint8()}
            holes = out.alpha < COVERAGE_THRESHOLD
            timing["field_and_truth"] += time.perf_counter() - t
            t = time.perf_counter()
            videos["telea"] = telea_inpaint(videos["guidance"], holes, telea_radius)
            timing["telea"] += time.perf_counter() - t
            gen_seed = seed + 8 * int(scene_seed) + ARCBALL_DIRECTIONS.index(direction)
            if pipe is not None:
                t = time.perf_counter()
                videos["generated"] = _generate(pipe, plan.source, videos["guidance"], text, steps,
                                                guidance_scale, gen_seed)  # fmt: skip
                timing["generate"] += time.perf_counter() - t
                videos["kept"] = keep_covered(videos["generated"], videos["guidance"], ~holes)
            t = time.perf_counter()
            scores = {m: score_video(videos[m], truth, out.alpha, src.rgb[-1]) for m in methods}
            runs.append(
                {
                    "name": f"synth-{scene_seed}",
                    "seed": int(scene_seed),
                    "direction": direction,
                    "references": refs,
                    "prompt": text if pipe is not None else None,
                    "generator_seed": gen_seed if pipe is not None else None,
                    "coverage": [float(c) for c in (~holes).mean(axis=(1, 2))],
                    "hole_fraction": float(holes.mean()),
                    "lpips_reason": scores["guidance"]["lpips_reason"],
                    "methods": {
                        m: {k: v for k, v in sc.items() if k != "lpips_reason"} for m, sc in scores.items()
                    },
                }
            )
            timing["scoring"] += time.perf_counter() - t
            if _on_sheet(direction, plan, sheet_runs, len(sheet)):
                sheet.append((f"{scene_seed}/{direction}", {**videos, "truth": truth}))
            if task is not None:
                progress.advance(task)
    lp = next((r["lpips_reason"] for r in runs if r["lpips_reason"]), None)
    for r in runs:
        r.pop("lpips_reason")
    lp_available = any(r["methods"]["guidance"]["last_frame"]["lpips"] is not None for r in runs)
    protocol = _protocol(plan, T, (H, W), degrees, field, tracks_method, references, backend, telea_radius)
    if pipe is not None:
        protocol["sampling"] = {
            "steps": steps,
            "guidance_scale": guidance_scale,
            "seed": seed,
            "generator_seed": "seed + 8·scene seed + direction index",
            "prompt": "scene caption" if prompt is None else prompt,
            "device": str(pipe._execution_device),
            "dtype": str(pipe.transformer.dtype).removeprefix("torch."),
            "offload": offload,
        }
    sheet_img = contact_sheet(contact_sheet_rows(sheet), _sheet_frames(T), _thumb(W)) if sheet else None
    return RepairReport.build(
        protocol,
        methods,
        runs,
        lpips="available" if lp_available else _unavailable(lp),
        timings=timing,
        seconds=time.perf_counter() - t0,
        sheet=sheet_img,
    )


def _generate(
    pipe, source, guidance, prompt, steps, guidance_scale, seed
) -> np.ndarray:  # [T, H, W, 3] uint8
    from gsdit.dit.generate import generate_from_guidance  # torch + diffusers: only with a DiT

    (video,) = generate_from_guidance(
        [guidance], source, prompt=prompt, num_inference_steps=steps, guidance_scale=guidance_scale,
        seed=seed, pipe=pipe,
    )  # fmt: skip
    return video


def _protocol(plan, T, size, degrees, field, tracks_method, references, backend, telea_radius) -> dict:
    """The report's protocol record (``sampling`` filled in by the caller when a DiT ran)."""
    return {
        "seeds": list(plan.seeds),
        "frames": T,
        "size": list(size),
        "native_size": plan.native or plan.size is None,
        "trajectory": f"arcball:DIR:{degrees:g}",
        "degrees": degrees,
        "directions": list(plan.directions),
        "field": field if references is None else f"multi-reference ({references})",
        "field_kind": field,
        "references": references,
        "tracks": tracks_method if field == "tracks" or references is not None else None,
        "backend": backend,
        "coverage_threshold": COVERAGE_THRESHOLD,
        "holes": f"guidance alpha < {COVERAGE_THRESHOLD}",
        "guidance_input": "the render as uint8 frames (what GS-DiT reads)",
        "telea": {
            "radius_px": telea_radius,
            "method": "cv2.inpaint INPAINT_TELEA",
            "mask": "holes, per frame",
        },
        "dit": plan.source,
        "sampling": None,
        "per_frame_reference": "ray-cast true novel view c2w_src(t) @ offset(t) at time t",
        "last_frame_reference": "original last frame (the arcball's last camera is the source camera)",
        "ssim_mask": "full-image SSIM map averaged over the region, 5-px border excluded",
    }


def _on_sheet(direction: str, plan: RepairPlan, sheet_runs: int, taken: int) -> bool:
    if taken >= sheet_runs:
        return False
    if len(plan.seeds) == 1:
        return True  # one scene: its first directions
    return direction == plan.directions[0]


def _sheet_frames(T: int) -> list[int]:
    return sorted({T // 4, (3 * T) // 8, T // 2, (5 * T) // 8})  # around the turning point: large holes


def _thumb(W: int) -> int:
    return int(min(256, max(128, 2 * W)))


def contact_sheet_rows(sheet: list[tuple[str, dict[str, np.ndarray]]]) -> list[tuple[str, np.ndarray]]:
    """Rows of the contact sheet: per chosen run, guidance | Telea | GS-DiT (when run) | ground truth."""
    names = {"guidance": "guidance", "telea": "Telea", "generated": "GS-DiT", "kept": "covered kept",
             "truth": "truth"}  # fmt: skip
    return [(f"{label} {names[m]}", videos[m]) for label, videos in sheet for m in names if m in videos]
