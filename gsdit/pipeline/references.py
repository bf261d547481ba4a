"""``--references``: the multi-reference field of a clip (:mod:`gsdit.field.multi`).

Each reference frame r is carried through time either by the clip's camera poses (a static scene seen by
a posed camera: frame r lifted once, :func:`~gsdit.field.from_reference_frame`) or by dense 3D tracks of
every pixel of frame r, forward and backward in time (``--tracker``: the shipped D3D-PT by default). The
references are fused so each surface is drawn once; ``auto`` picks them greedily.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping

import numpy as np

from gsdit.core.depth import valid_depth
from gsdit.core.tracks import Tracks
from gsdit.errors import InputError
from gsdit.field import PseudoGaussianField, from_reference_frame, from_tracks
from gsdit.field.multi import (
    ReferenceField,
    choose_references,
    fuse_references,
    parse_references,
    pose_distance,
    time_distance,
)
from gsdit.io.clip import Clip
from gsdit.pipeline.options import FieldFrom, FieldOptions

__all__ = [
    "MOTIONS",
    "TRACKERS",
    "check_reference_options",
    "check_reference_clip",
    "reference_motion",
    "build_multi_reference",
]

log = logging.getLogger(__name__)

MOTIONS = ("auto", "tracks", "poses")
TRACKERS = ("d3dpt", "dis")


def check_reference_options(opts: FieldOptions) -> None:
    """The multi-reference options that need no file."""
    if opts.motion not in MOTIONS:
        raise InputError(f"--motion must be one of {', '.join(MOTIONS)}, got {opts.motion!r}")
    if opts.tracker not in TRACKERS:
        raise InputError(f"--tracker must be one of {', '.join(TRACKERS)}, got {opts.tracker!r}")
    if opts.references is None:
        return
    parse_references(opts.references, 1 << 30)  # the syntax; frames are checked against the clip later
    if opts.tracks is not None or opts.static_frame is not None or opts.field_from is FieldFrom.tracks:
        raise InputError("--references builds its own field: drop --tracks, --field-from, --static-frame")


def check_reference_clip(clip: Clip, opts: FieldOptions) -> None:
    """The multi-reference options against the loaded clip (its frame count, its poses), before depth
    models and tracking run: frames outside the clip, ``--motion poses`` without poses."""
    if opts.references is None:
        return
    parse_references(opts.references, clip.num_frames)
    reference_motion(clip, opts)


def reference_motion(clip: Clip, opts: FieldOptions) -> str:
    """``poses`` or ``tracks`` for this clip (``auto``: poses when the clip is posed)."""
    motion = opts.motion
    if motion == "auto":
        motion = "poses" if clip.c2w is not None else "tracks"
    if motion == "poses" and clip.c2w is None:
        raise InputError("--motion poses needs camera poses (an RGB-D folder with poses, or --poses)")
    return motion


def build_multi_reference(
    clip: Clip, opts: FieldOptions, progress=None, tracks: Mapping[int, Tracks] | None = None
) -> tuple[PseudoGaussianField, list[int], list[np.ndarray]]:
    """The fused field of ``opts.references`` on ``clip``; returns it, the reference frames and the
    per-frame source coverage after each greedy step (one entry for an explicit list). ``tracks``: dense
    tracks of some reference frames already computed (``{r: tracks of frame r}``), used instead of running
    ``opts.tracker`` on those frames (``gsdit prepare`` tracks in its own stage)."""
    if clip.depth is None:
        raise InputError("--references needs depth: pass --depth (or an RGB-D folder)")
    if not valid_depth(clip.depth).any():
        raise InputError("the depth has no valid value (all zero or non-finite)")
    spec = parse_references(opts.references, clip.num_frames)
    motion = reference_motion(clip, opts)
    build = (
        _pose_builder(clip, opts) if motion == "poses" else _track_builder(clip, opts, progress, tracks or {})
    )
    distance = pose_distance(clip.c2w) if motion == "poses" else time_distance
    if spec == "auto":
        fused, refs, history = choose_references(
            build,
            clip.num_frames,
            distance=distance,
            on_step=lambda r, cov: log.info(
                "references %s: least-covered frame %d at %.3f", r, int(np.argmin(cov)), cov.min()
            ),
        )
    else:
        fused, refs, history = fuse_references([build(r) for r in spec], distance), list(spec), []
    log.info("multi-reference field (%s): frames %s, %d Gaussians", motion, refs, fused.num_gaussians)
    return fused, refs, history


def _pose_builder(clip: Clip, opts: FieldOptions):
    def build(r: int) -> ReferenceField:
        f = from_reference_frame(clip.frames, clip.depth, clip.K, clip.c2w, reference=r, opacity=opts.opacity)
        return ReferenceField(f)  # the surface rule needs no seen (seen_by_poses for the visibility rule)

    return build


def _track_builder(clip: Clip, opts: FieldOptions, progress, given: Mapping[int, Tracks]):
    trackers = []  # made on the first reference without given tracks

    def run_tracker(r: int) -> Tracks:
        if not trackers:
            from gsdit.tracking import make_tracker  # noqa: PLC0415 - torch and the weights only when tracking

            trackers.append(make_tracker(opts.tracker, clip.frames, clip.depth, clip.K))
        task = progress.add_task(f"track reference {r}", total=None) if progress is not None else None
        tr = trackers[0].track(r)
        if task is not None:
            progress.update(task, total=1, completed=1)
        return tr

    def build(r: int) -> ReferenceField:
        tr = given[r] if r in given else run_tracker(r)
        f = from_tracks(tr, clip.frames, K=clip.K, opacity=opts.opacity, keep_occluded=not opts.drop_occluded)
        return ReferenceField(f)  # the surface rule needs no seen (seen_by_tracks for the visibility rule)

    return build
