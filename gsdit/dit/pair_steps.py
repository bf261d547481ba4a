"""The steps that turn one clip into its GS-DiT training pair, shared by
:func:`gsdit.dit.pairs.build_clip_pair` (``gsdit dit pairs --clips``) and the stages of ``gsdit prepare``
(:mod:`gsdit.prepare.stages`), so that both make the same pair from the same clip and
:class:`~gsdit.dit.pair_options.PairOptions`:

========================  ============================================================================
step                      what
========================  ============================================================================
:func:`decode_pair_clip`  the clip's first ``frames`` frames, resized and cropped to ``size``
:func:`add_depth_file`    its depth file (registered with its frames) and depth completion (``with_depth``)
:func:`add_model_depth`   the depth model's depth, for a clip without depth file
:func:`add_given_tracks`  frame 0's tracks given with the clip (``NAME/tracks.npz``), checked
:func:`track_frame0`      else frame 0's dense 3D tracks from ``opts.tracker`` (``make_tracker``)
:func:`pair_field`        the field: frame 0 as the only reference of the multi-reference field code
                          (``build_multi_reference``), the given tracks' field, or per-frame depth lifting
:func:`render_pair`       the field along the clip's own cameras, with its coverage (``render_pair_guidance``)
:func:`pair_record`       the ``pair.json`` record
:func:`write_clip_pair`   the pair folder (``write_pair``: video.mp4, guidance.mp4, caption.txt, coverage.npz,
                          pair.json), whole or not at all
========================  ============================================================================

A clip between steps is a :class:`PairClip` (the :class:`~gsdit.io.clip.Clip`, its caption, frame 0's tracks
and where depth and tracks came from).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, replace
from enum import Enum
from pathlib import Path

import numpy as np

from gsdit.core.depth import valid_depth
from gsdit.core.tracks import Tracks
from gsdit.depth import DepthModel
from gsdit.dit.checks import check_size
from gsdit.dit.pair_files import hole_fractions, render_pair_guidance, write_pair
from gsdit.dit.pair_options import PAIR_FORMAT, PairOptions, pair_field_options
from gsdit.errors import InputError
from gsdit.field import PseudoGaussianField, RenderedVideo
from gsdit.io.clip import Clip
from gsdit.pipeline.field import build_field, track_field
from gsdit.pipeline.options import ClipOptions, DepthOptions, FieldFrom
from gsdit.pipeline.references import TRACKERS, build_multi_reference, check_reference_clip
from gsdit.pipeline.reshoot import depth_summary
from gsdit.pipeline.source import brings_own_depth, load_source, with_depth

__all__ = [
    "PairClip",
    "PairField",
    "options_record",
    "check_pair_shape",
    "decode_pair_clip",
    "add_depth_file",
    "add_model_depth",
    "add_given_tracks",
    "uses_given_tracks",
    "needs_depth_model",
    "needs_tracker",
    "track_frame0",
    "pair_field",
    "render_pair",
    "pair_record",
    "write_clip_pair",
]


@dataclass(frozen=True)
class PairClip:
    """A clip on its way to a pair: the clip as loaded (T frames of H×W, depth [T,H,W] metres once added),
    its caption, frame 0's dense tracks (given or tracked) and where depth and tracks came from."""

    clip: Clip
    caption: str = ""
    tracks: Tracks | None = None  # frame 0's tracks of the clip as loaded
    tracks_from: str | None = None  # "tracks.npz" / "given" (given with the clip), or the tracker's name
    depth_from: str | None = None  # the depth file's name / "given" / "rgbd" / "model NAME" / None (none yet)

    @property
    def given_tracks(self) -> bool:
        """Tracks that came with the clip (not computed by :func:`track_frame0`)."""
        return self.tracks is not None and self.tracks_from not in TRACKERS


@dataclass(frozen=True)
class PairField:
    """The field of a pair and what its record says about it."""

    field: PseudoGaussianField
    references: list[int] | None  # [0] for frame 0's tracks, None for depth lifting
    tracks_from: str | None  # the tracker's name, "tracks.npz" / "given", or None


def options_record(opts: PairOptions) -> dict:
    """The ``options`` of ``pair.json`` (JSON-able; the enums as their values)."""
    return {k: (v.value if isinstance(v, Enum) else v) for k, v in asdict(opts).items()}


def check_pair_shape(clip: Clip, opts: PairOptions, where: str) -> Clip:
    """The clip's first ``opts.frames`` frames, at ``opts.size`` (else a size training accepts)."""
    if clip.num_frames < opts.frames:
        raise InputError(f"{where}: has {clip.num_frames} frames, GS-DiT pairs need {opts.frames} (--frames)")
    if clip.num_frames != opts.frames:
        n = opts.frames
        depth = None if clip.depth is None else clip.depth[:n]
        clip = clip.with_(frames=clip.frames[:n], depth=depth, depth_completed=None, c2w=None, masks=None)
    hw = opts.hw
    if hw is None:
        check_size(clip.height, clip.width, f"{where}: frame size (pass --size)")
    elif (clip.height, clip.width) != hw:
        raise InputError(f"{where}: frames are {clip.height}x{clip.width}, --size asks for {hw[0]}x{hw[1]}")
    return clip


def decode_pair_clip(
    video: Path, opts: PairOptions, where: str, caption: str = "", resize_mode: str = "crop"
) -> PairClip:
    """Step 1: ``video`` (a video file, a frame folder or an RGB-D folder) as the clip of a pair."""
    clip_opts = ClipOptions(video=Path(video), frames=opts.frames, size=opts.size, resize_mode=resize_mode)
    clip = check_pair_shape(load_source(clip_opts), opts, where)
    return PairClip(clip, caption, depth_from="rgbd" if brings_own_depth(clip_opts) else None)


def _depth_options(opts: PairOptions, depth: str | None = None) -> DepthOptions:
    return DepthOptions(depth=depth, median_depth=opts.median_depth, complete_depth=opts.complete_depth)


def add_depth_file(
    pc: PairClip, opts: PairOptions, depth_file: Path | None, label: str | None = None
) -> PairClip:
    """Step 2: the clip's depth file (``.npz``/``.npy``/PNGs, registered with its frames; ``label``: what
    ``pair.json`` calls it, default its file name), and the clip's depth completed (``opts.complete_depth``).
    Without a file, depth the clip already has (RGB-D) is completed; a clip without depth is unchanged."""
    clip = with_depth(pc.clip, _depth_options(opts, None if depth_file is None else str(depth_file)), False)
    if depth_file is None:
        return replace(pc, clip=clip)
    return replace(pc, clip=clip, depth_from=label or Path(depth_file).name)


def needs_depth_model(pc: PairClip) -> bool:
    """Without depth no field can be built, except one from given tracks."""
    return pc.clip.depth is None and pc.tracks is None


def add_model_depth(pc: PairClip, opts: PairOptions, model: DepthModel) -> PairClip:
    """Step 2b: the depth of ``model`` (completed) for a clip that needs it (:func:`needs_depth_model`)."""
    if not needs_depth_model(pc):
        return pc
    clip = with_depth(pc.clip, _depth_options(opts), progress=False, model=model)
    return replace(pc, clip=clip, depth_from=f"model {model.name}")


def uses_given_tracks(opts: PairOptions) -> bool:
    """Whether given tracks are used: a field of frame 0's tracks, not a multi-reference one."""
    return opts.field_from is FieldFrom.tracks and opts.references is None


def add_given_tracks(pc: PairClip, opts: PairOptions, tracks: Tracks | None, what: str) -> PairClip:
    """Step 3a: frame 0's ``tracks`` given with the clip (``what``: "tracks.npz", "given"), checked against
    the clip as loaded; ignored where the options build no field of frame 0's tracks."""
    if tracks is None or not uses_given_tracks(opts):
        return pc
    label = "the given tracks" if what == "given" else what
    if tracks.query_frame != 0:
        raise InputError(f"{label} tracks frame {tracks.query_frame}; pairs need frame 0's tracks")
    shape = (pc.clip.num_frames, pc.clip.height, pc.clip.width)
    if tracks.shape != shape:
        raise InputError(f"{label} is {tracks.shape}, the clip as loaded is {shape} (--frames, --size)")
    return replace(pc, tracks=tracks, tracks_from=what)


def needs_tracker(pc: PairClip, opts: PairOptions) -> bool:
    """Whether the pair runs ``opts.tracker`` (a track field without given tracks)."""
    return opts.field_from is FieldFrom.tracks and pc.tracks is None


def track_frame0(pc: PairClip, opts: PairOptions, **tracker_options) -> PairClip:
    """Step 3b: frame 0's dense 3D tracks from ``opts.tracker`` (``gsdit.tracking.make_tracker``, with
    ``tracker_options``, e.g. D3D-PT's ``weights``, ``device``, ``init``) for a frame-0 field without given
    tracks; unchanged otherwise (a multi-reference field tracks its references in :func:`pair_field`)."""
    if not (uses_given_tracks(opts) and pc.tracks is None):
        return pc
    clip = pc.clip
    if clip.depth is None:
        raise InputError("no depth to track with: give a depth file or a depth model")
    if not valid_depth(clip.depth).any():
        raise InputError("the depth has no valid value (all zero or non-finite)")
    from gsdit.tracking import make_tracker  # noqa: PLC0415 - torch and the weights only when tracking

    tracks = make_tracker(opts.tracker, clip.frames, clip.depth, clip.K, **tracker_options).track(0)
    return replace(pc, tracks=tracks, tracks_from=opts.tracker)


def pair_field(pc: PairClip, opts: PairOptions, progress=None) -> PairField:
    """Step 4: the pseudo 4D Gaussian field. Frame 0's tracks (:func:`track_frame0`) make the one-reference
    field of the multi-reference code (``gsdit render --references 1``); given tracks their track field;
    ``--references`` a multi-reference field (tracked here); ``--field-from depth`` per-frame lifting."""
    fopts = pair_field_options(opts)
    if opts.field_from is FieldFrom.depth:
        return PairField(build_field(pc.clip, fopts), None, None)
    if pc.given_tracks:
        return PairField(track_field(pc.clip, pc.tracks, fopts), [0], pc.tracks_from)
    check_reference_clip(pc.clip, fopts)
    given = None if pc.tracks is None else {0: pc.tracks}
    fld, refs, _ = build_multi_reference(pc.clip, fopts, progress, tracks=given)
    return PairField(fld, refs, pc.tracks_from or opts.tracker)


def render_pair(pf: PairField, pc: PairClip, opts: PairOptions) -> RenderedVideo:
    """Step 5: the field along the clip's own cameras: rgb [T,H,W,3] in [0, 1] (holes black), alpha."""
    return render_pair_guidance(pf.field, pc.clip.num_frames, opts.backend.value, opts.sizing)


def pair_record(
    name: str, pc: PairClip, pf: PairField, video: RenderedVideo, opts: PairOptions, extra: dict | None = None
) -> dict:
    """Step 6: the ``pair.json`` record (:mod:`gsdit.dit.pairs`); ``extra``: more top-level entries."""
    clip = pc.clip
    return {
        "format": PAIR_FORMAT,
        "version": 1,
        "name": name,
        "frames": clip.num_frames,
        "height": clip.height,
        "width": clip.width,
        "fps": clip.fps,
        "K": np.asarray(clip.K).tolist(),
        "field": {
            "source": pf.field.source,
            "references": pf.references,
            "tracks": pf.tracks_from,
            "gaussians": pf.field.num_gaussians,
        },
        "depth": dict(source=pc.depth_from, **(depth_summary(clip) or {})),
        "hole_fraction": hole_fractions(video.alpha).tolist(),
        "options": options_record(opts),
        **(extra or {}),
    }


def write_clip_pair(
    out_dir: Path, name: str, pc: PairClip, video: RenderedVideo, record: dict, crf: int = 12
) -> Path:
    """Step 7: ``out_dir/name`` with every pair file (:func:`gsdit.dit.pair_files.write_pair`)."""
    return write_pair(Path(out_dir), name, pc.clip.frames, video, pc.caption, pc.clip.fps, record, crf=crf)
