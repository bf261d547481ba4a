"""Training pairs for GS-DiT: (video, guidance, caption) by rendering pseudo 4D Gaussian fields.

GS-DiT learns to turn the render of a pseudo 4D Gaussian field into the real video. As in the paper
(§3.3), the field of a training clip is built from the dense 3D tracks of its **first frame** and rendered
along the clip's own cameras (the identity relative trajectory, ``static``): the guidance shows frame 0's
content carried along its tracks, with **holes** (black, coverage α < 0.5) where content that frame 0
does not see enters — the background a moving object uncovers, what the camera pans onto — and the
artefacts of splatting, as novel views show at inference.

Inputs of :func:`build_clip_pairs` (``gsdit dit pairs --clips CLIPS``)::

    CLIPS/NAME/video.mp4 | NAME/frames/   the clip: its first --frames frames, resized and cropped to --size
    CLIPS/NAME/depth.npz | depth.npy      metric depth [T,H,W] (optional: else --depth MODEL, by default
                                          gsdit.depth.DEFAULT_DEPTH_MODEL; holes completed unless
                                          --no-complete-depth, as gsdit render does)
    CLIPS/NAME/tracks.npz                 optional: frame 0's dense tracks of the clip as loaded (the
                                          tracks.npz of `gsdit track` with the same --frames and --size),
                                          used instead of running --tracker
    CLIPS/NAME/caption.txt                optional: the prompt

Output, per pair (synthetic and clip pairs alike; :mod:`gsdit.dit.data` reads the first three)::

    PAIRS/NAME/video.mp4      the clip as loaded (the target), H.264 crf 12
    PAIRS/NAME/guidance.mp4   the field rendered along the clip's own cameras, holes black; same frames/size
    PAIRS/NAME/caption.txt    the prompt (may be empty)
    PAIRS/NAME/coverage.npz   alpha [T,H,W] uint8 = ⌊255·α + ½⌋ of the render's coverage α (lossless, unlike
                              the mp4): hole ⇔ alpha < 128 ⇔ α < 0.5 (gsdit.dit.pair_files.read_coverage)
    PAIRS/NAME/pair.json      the record: format "gsdit-dit-pair", frames/size/fps/K, field (source,
                              references, tracks, Gaussians), depth (source, completed and missing
                              fractions), hole_fraction per frame, and the options it was made with

The field of a clip (:class:`~gsdit.dit.pair_options.PairOptions`): by default frame 0's tracks from the
shipped D3D-PT (``--tracker``), built by the same pipeline code as ``gsdit render --references 1``
(:func:`gsdit.pipeline.references.build_multi_reference`); ``NAME/tracks.npz`` instead when present;
``--references auto|N|i,j,k`` a multi-reference field (fewer holes); ``--field-from depth`` per-frame depth
lifting (the guidance is the video itself, no holes: the former behaviour, for ablations). The appendix
baselines Inpainting-A/-B need no render: ``gsdit dit prepare --guidance-source inpaint-a|inpaint-b``
builds them from ``video.mp4``.

Every option, clip, depth file and existing pair folder is checked before the first pair is written
(:func:`plan_clip_pairs`), and a pair folder appears whole or not at all. A finished pair whose
``pair.json`` records the same options is kept (runs resume); one made otherwise is refused.
:func:`build_clip_pair` does one clip (a folder or :class:`ClipArrays`) for a distributed job; equal inputs
give byte-identical files (same software, same thread count).

:func:`build_synth_pairs`: procedural scenes (:mod:`gsdit.synth`) with their *exact* dense tracks from
frame 0 (``field_from="tracks"``) or per-frame depth lifting (``"depth"``), seeds from the training range
(:data:`DIT_PAIRS_BASE_SEED` + i), never the held-out evaluation seeds.
"""

from __future__ import annotations

import json
import logging
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from gsdit.core.seeds import DIT_PAIRS_BASE_SEED, check_train_seeds
from gsdit.core.tracks import Tracks
from gsdit.depth import DepthModel, is_model_source, load_default_depth_model
from gsdit.dit.pair_files import hole_fractions, render_pair_guidance, write_pair
from gsdit.dit.pair_options import PAIR_FORMAT, PairOptions, check_pair_options, check_pairs_options
from gsdit.dit.pair_steps import (
    PairClip,
    add_depth_file,
    add_given_tracks,
    add_model_depth,
    check_pair_shape,
    decode_pair_clip,
    needs_depth_model,
    needs_tracker,
    options_record,
    pair_field,
    pair_record,
    render_pair,
    track_frame0,
    uses_given_tracks,
    write_clip_pair,
)
from gsdit.errors import InputError
from gsdit.field import from_depth, from_tracks
from gsdit.io.clip import Clip
from gsdit.io.tracks import load_tracks
from gsdit.synth import make_scene, render_scene
from gsdit.synth.groundtruth import dense_tracks
from gsdit.utils.names import safe_name

__all__ = [
    "PairOptions",
    "ClipArrays",
    "ClipPlan",
    "check_pairs_options",
    "build_synth_pairs",
    "build_clip_pair",
    "load_pair_clip",
    "plan_clip_pairs",
    "build_clip_pairs",
    "load_pair_depth_model",
]

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class ClipArrays:
    """A clip given as arrays instead of a folder (what a distributed preparation job holds)."""

    name: str  # the pair folder's name
    frames: np.ndarray  # [T, H, W, 3] uint8 (the first PairOptions.frames are used)
    K: np.ndarray  # [3, 3] intrinsics
    fps: float = 24.0
    depth: np.ndarray | None = None  # [T, H, W] metres (0 / non-finite: none); None: the depth model
    tracks: Tracks | None = None  # frame 0's dense tracks; None: run PairOptions.tracker
    caption: str = ""


@dataclass
class ClipPlan:
    """What :func:`plan_clip_pairs` checked: the clip folders to build, those already built, the model."""

    clips_dir: Path
    out_dir: Path
    options: PairOptions
    todo: list[str] = field(default_factory=list)
    done: list[str] = field(default_factory=list)
    depth_model: DepthModel | None = None


def _first(*paths: Path) -> Path | None:
    return next((p for p in paths if p.exists()), None)


def _load_folder(src: Path, opts: PairOptions) -> PairClip:
    video = _first(src / "video.mp4", src / "frames")
    if video is None:
        raise InputError(f"clip {src}: needs video.mp4 (or a frames/ folder)")
    caption = (src / "caption.txt").read_text().strip() if (src / "caption.txt").exists() else ""
    pc = decode_pair_clip(video, opts, f"clip {src.name}", caption)
    pc = add_depth_file(pc, opts, _first(src / "depth.npz", src / "depth.npy"))
    tracks_file = src / "tracks.npz"
    if tracks_file.exists() and uses_given_tracks(opts):
        pc = add_given_tracks(pc, opts, load_tracks(tracks_file), "tracks.npz")
    return pc


def _load_arrays(a: ClipArrays, opts: PairOptions) -> PairClip:
    where = f"clip {a.name}"
    frames = np.asarray(a.frames)
    if frames.ndim != 4 or frames.shape[-1] != 3 or frames.dtype != np.uint8:
        raise InputError(f"{where}: frames must be uint8 [T,H,W,3], got {frames.dtype} {frames.shape}")
    if a.depth is not None and np.shape(a.depth) != frames.shape[:3]:
        raise InputError(f"{where}: depth is {np.shape(a.depth)}, the frames are {frames.shape[:3]}")
    clip = Clip(frames=frames, fps=a.fps, K=a.K, depth=a.depth, name=a.name)
    pc = PairClip(
        check_pair_shape(clip, opts, where), a.caption, depth_from="given" if a.depth is not None else None
    )
    pc = add_depth_file(pc, opts, None)  # completes the given depth
    return add_given_tracks(pc, opts, a.tracks, "given")


def load_pair_clip(source: str | Path | ClipArrays, opts: PairOptions) -> PairClip:
    """A clip folder (layout in the module docstring) or :class:`ClipArrays` loaded and checked: frames,
    depth file, given tracks, caption (the first steps of :mod:`gsdit.dit.pair_steps`); no model runs."""
    if isinstance(source, ClipArrays):
        return _load_arrays(source, opts)
    try:
        return _load_folder(Path(source), opts)
    except InputError as e:
        msg = str(e)
        raise InputError(msg if msg.startswith("clip ") else f"clip {Path(source).name}: {msg}") from None


def load_pair_depth_model(opts: PairOptions, device: str = "cpu") -> DepthModel:
    """The depth model for clips without depth files, on ``device``: ``opts.depth`` (a model folder or hub
    id), else :data:`gsdit.depth.DEFAULT_DEPTH_MODEL`; offline without a local copy, one InputError."""
    if opts.depth is None:
        return load_default_depth_model(device=device)
    if not is_model_source(opts.depth):
        raise InputError(
            f"--depth {opts.depth}: give a depth model (a folder with config.json or a hub id); depth "
            "files go in each clip folder as NAME/depth.npz or NAME/depth.npy"
        )
    return DepthModel.from_pretrained(opts.depth, device=device)


def _check_tracker(opts: PairOptions) -> None:
    """The tracker's weights are there (before the first pair is written)."""
    if opts.tracker == "d3dpt":
        from gsdit.tracking.predictor import D3DPTPredictor  # noqa: PLC0415 - torch, only when tracking

        D3DPTPredictor.from_pretrained()  # MethodUnavailable (an InputError) without the shipped weights


def _finished(pair_dir: Path, opts: PairOptions) -> bool:
    """True when ``pair_dir`` holds a pair made with ``opts``; an error when it holds anything else."""
    if not pair_dir.exists():
        return False
    rec = None
    try:
        rec = json.loads((pair_dir / "pair.json").read_text())
    except (OSError, ValueError):
        pass
    if (
        isinstance(rec, dict)
        and rec.get("format") == PAIR_FORMAT
        and rec.get("options") == options_record(opts)
    ):
        return True
    raise InputError(
        f"{pair_dir} exists but was not made with these options (its pair.json differs or is missing): "
        "write to another --out or remove it"
    )


def build_clip_pair(
    source: str | Path | ClipArrays,
    out_dir: str | Path,
    options: PairOptions | None = None,
    depth_model: DepthModel | None = None,
    progress=None,
) -> dict:
    """Make the pair of one clip — a folder (layout in the module docstring) or :class:`ClipArrays` — as
    ``out_dir/NAME`` and return its ``pair.json`` record. Checks everything before writing; a finished pair
    made with the same options is kept and its record returned. ``depth_model``: a loaded model for clips
    without depth (else loaded here when needed, :func:`load_pair_depth_model`). Deterministic. The steps
    are those of :mod:`gsdit.dit.pair_steps`, which ``gsdit prepare`` runs as its stages."""
    opts = options or PairOptions()
    check_pair_options(opts)
    name = source.name if isinstance(source, ClipArrays) else Path(source).name
    safe_name(name, "clip name")
    out_dir = Path(out_dir)
    if _finished(out_dir / name, opts):
        return json.loads((out_dir / name / "pair.json").read_text())
    pc = load_pair_clip(source, opts)
    if needs_depth_model(pc):
        pc = add_model_depth(pc, opts, depth_model or load_pair_depth_model(opts))
    pc = track_frame0(pc, opts)
    pf = pair_field(pc, opts, progress)
    video = render_pair(pf, pc, opts)
    record = pair_record(name, pc, pf, video, opts)
    write_clip_pair(out_dir, name, pc, video, record)
    h = record["hole_fraction"]
    log.info("pair %s: holes %.1f %% of frame 0, %.1f %% of the last frame", name, 100 * h[0], 100 * h[-1])
    return record


def _clip_names(clips_dir: Path) -> list[str]:
    if not clips_dir.is_dir():
        raise InputError(f"clips folder not found: {clips_dir}")
    names = sorted(p.name for p in clips_dir.iterdir() if p.is_dir() and not p.name.startswith("."))
    if not names:
        raise InputError(f"{clips_dir}: no clip folders (NAME/video.mp4 + NAME/depth.npz)")
    return names


def plan_clip_pairs(
    clips_dir: str | Path, out_dir: str | Path, options: PairOptions | None = None
) -> ClipPlan:
    """Check every option, clip folder (frames, size, depth and tracks files) and existing pair folder, and
    load the depth model and the tracker weights that will be needed; writes nothing."""
    opts = options or PairOptions()
    check_pair_options(opts)
    clips_dir, out_dir = Path(clips_dir), Path(out_dir)
    plan = ClipPlan(clips_dir, out_dir, opts)
    need_model = need_tracker = False
    for name in _clip_names(clips_dir):
        if _finished(out_dir / name, opts):
            plan.done.append(name)
            continue
        pc = load_pair_clip(clips_dir / name, opts)  # read and checked now, built later
        need_model |= needs_depth_model(pc)
        need_tracker |= needs_tracker(pc, opts)
        plan.todo.append(name)
    if need_model:
        plan.depth_model = load_pair_depth_model(opts)
    if need_tracker:
        _check_tracker(opts)
    return plan


def build_clip_pairs(
    clips_dir: str | Path,
    out_dir: str | Path,
    options: PairOptions | None = None,
    on_pair: Callable[[int], None] | None = None,
    plan: ClipPlan | None = None,
) -> Path:
    """Pairs of every ``CLIPS/NAME`` folder (module docstring), checked first (:func:`plan_clip_pairs`,
    or a ``plan`` made by the caller); ``on_pair(i)`` after the i-th clip."""
    plan = plan or plan_clip_pairs(clips_dir, out_dir, options)
    names = sorted(plan.done + plan.todo)
    for i, name in enumerate(names):
        if name in plan.todo:
            build_clip_pair(plan.clips_dir / name, plan.out_dir, plan.options, depth_model=plan.depth_model)
        if on_pair:
            on_pair(i)
    return plan.out_dir


def _synth_caption(scene) -> str:
    kinds = [o.kind for o in scene.objects[2:]]
    parts = [
        f"{kinds.count(k)} {k}{'es' if k == 'box' else 's'}" for k in ("sphere", "box") if kinds.count(k)
    ]
    return f"a room with a patterned floor and walls, {' and '.join(parts)} moving, filmed by a moving camera"


def build_synth_pairs(
    out_dir: str | Path,
    num: int,
    frames: int = 49,
    height: int = 320,
    width: int = 512,
    field_from: str = "tracks",
    base_seed: int = DIT_PAIRS_BASE_SEED,
    backend: str = "auto",
    on_pair: Callable[[int], None] | None = None,
) -> Path:
    """Write ``num`` synthetic pairs (resumable: finished pairs are kept)."""
    if field_from not in ("tracks", "depth"):
        raise InputError(f"field_from must be 'tracks' or 'depth', got {field_from!r}")
    if num <= 0:
        raise InputError(f"num must be positive, got {num}")
    check_pairs_options(frames, (height, width))
    check_train_seeds(base_seed, num)
    out_dir = Path(out_dir)
    for i in range(num):
        name = f"synth-{base_seed + i:08d}"
        if (out_dir / name / "caption.txt").exists():
            if on_pair:
                on_pair(i)
            continue
        scene = make_scene(seed=base_seed + i, num_frames=frames, height=height, width=width)
        r = render_scene(scene)
        if field_from == "tracks":
            fld = from_tracks(dense_tracks(scene, query_frame=0), r.rgb, K=scene.K)
        else:
            fld = from_depth(r.rgb, r.depth, scene.K)
        video = render_pair_guidance(fld, frames, backend)
        record = {
            "format": PAIR_FORMAT,
            "version": 1,
            "name": name,
            "frames": frames,
            "height": height,
            "width": width,
            "fps": scene.fps,
            "K": scene.K.tolist(),
            "field": {"source": fld.source, "references": [0] if field_from == "tracks" else None,
                      "tracks": "exact" if field_from == "tracks" else None, "gaussians": fld.num_gaussians},
            "depth": {"source": "exact"},
            "scene_seed": base_seed + i,
            "hole_fraction": hole_fractions(video.alpha).tolist(),
            "options": {"frames": frames, "size": f"{height}x{width}", "field_from": field_from,
                        "backend": backend},
        }  # fmt: skip
        write_pair(out_dir, name, r.rgb, video, _synth_caption(scene), scene.fps, record)
        if on_pair:
            on_pair(i)
    return out_dir
