"""Building the pseudo 4D Gaussian field of a clip: the choice of builder, and an optional rigid edit."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gsdit.core.depth import valid_depth
from gsdit.core.tracks import Tracks
from gsdit.errors import InputError
from gsdit.field import (
    PseudoGaussianField,
    RigidEdit,
    apply_rigid_edit,
    from_depth,
    from_reference_frame,
    from_tracks,
)
from gsdit.field.builders import check_field_params
from gsdit.field.edit import parse_axis, parse_vector
from gsdit.field.multi import reference_mask
from gsdit.field.sizing import SIZINGS
from gsdit.io.clip import Clip
from gsdit.io.tracks import load_tracks
from gsdit.pipeline.options import EditOptions, FieldFrom, FieldOptions
from gsdit.pipeline.references import build_multi_reference, check_reference_options
from gsdit.pipeline.source import load_edit_mask

__all__ = ["PreparedEdit", "prepare_edit", "check_field_options", "track_field", "build_field"]


@dataclass(frozen=True)
class PreparedEdit:
    """A validated edit: the rigid motion and the object mask it moves."""

    edit: RigidEdit
    mask: np.ndarray  # [T, H, W] or [H, W] bool


def check_field_options(opts: FieldOptions) -> None:
    """Everything about the field options that needs no file (fails before any work)."""
    check_field_params(opts.scale_px, opts.opacity, names=("--scale-px", "--opacity"))
    check_reference_options(opts)  # first: with --references, --tracks / --field-from are the conflict
    if opts.field_from is FieldFrom.tracks and opts.tracks is None:
        raise InputError("--field-from tracks needs --tracks tracks.npz")
    if opts.tracks is not None and opts.field_from is not FieldFrom.tracks:
        raise InputError("--tracks goes with --field-from tracks")
    if opts.sizing not in SIZINGS:
        raise InputError(f"--sizing must be one of {', '.join(SIZINGS)}, got {opts.sizing!r}")


def prepare_edit(clip: Clip, opts: EditOptions) -> PreparedEdit | None:
    """The edit of ``opts`` checked against the clip (ramp, axis, mask shape), or None without a mask."""
    if opts.edit_mask is None:
        return None
    edit = RigidEdit(
        rotation_deg=opts.edit_rotate,
        axis=parse_axis(opts.edit_axis),
        translation=parse_vector(opts.edit_translate, "--edit-translate"),
        start=opts.edit_start,
        end=opts.edit_end,
    )
    edit.ramp(clip.num_frames)  # validates the ramp
    return PreparedEdit(edit, load_edit_mask(opts.edit_mask, clip))


def track_field(
    clip: Clip, tracks: Tracks, opts: FieldOptions, what: str = "the tracks"
) -> PseudoGaussianField:
    """The track field of ``clip`` from dense ``tracks`` of its query frame (``--field-from tracks``), sized,
    coloured and with occluded points kept or dropped as ``opts`` says; ``what`` names the tracks in the
    error when their shape is not the clip's."""
    if tracks.shape != (clip.num_frames, clip.height, clip.width):
        raise InputError(
            f"{what} is {tracks.shape}, the clip is {(clip.num_frames, clip.height, clip.width)}"
        )
    return from_tracks(
        tracks,
        clip.frames,
        K=clip.K,
        scale_px=opts.scale_px,
        opacity=opts.opacity,
        keep_occluded=not opts.drop_occluded,
    )


def build_field(
    clip: Clip, opts: FieldOptions, edit: PreparedEdit | None = None, progress=None
) -> PseudoGaussianField:
    """The field of ``clip``: several references fused (``--references``), from its tracks
    (``--field-from tracks``), from one frame held static in the world (``--static-frame``, posed clips),
    or from per-frame depth lifting (the default)."""
    check_field_options(opts)
    query = None
    if opts.references is not None:
        field, _, _ = build_multi_reference(clip, opts, progress)
        if edit is None:
            return field
        mask = edit.mask if edit.mask.ndim == 3 else np.broadcast_to(edit.mask, clip.frames.shape[:3])
        return apply_rigid_edit(field, reference_mask(field, mask), edit.edit)
    if opts.field_from is FieldFrom.tracks:
        tr = load_tracks(opts.tracks)
        query = tr.query_frame
        field = track_field(clip, tr, opts, f"--tracks {opts.tracks.name}")
    else:
        if clip.depth is None:
            raise InputError("no depth: pass --depth (a file, a PNG folder or a depth model)")
        if not valid_depth(clip.depth).any():
            raise InputError("the depth has no valid value (all zero or non-finite)")
        if opts.static_frame is not None:
            if not 0 <= opts.static_frame < clip.num_frames:
                raise InputError(f"--static-frame {opts.static_frame} outside 0..{clip.num_frames - 1}")
            query = opts.static_frame
            field = from_reference_frame(
                clip.frames,
                clip.depth,
                clip.K,
                clip.c2w,
                reference=opts.static_frame,
                scale_px=opts.scale_px,
                opacity=opts.opacity,
            )
        else:
            field = from_depth(clip.frames, clip.depth, clip.K, scale_px=opts.scale_px, opacity=opts.opacity)
    if edit is None:
        return field
    mask = edit.mask
    if field.source == "tracks" and mask.ndim == 3:
        # Track fields: Gaussian n is the same point at every time; select on the reference frame.
        mask = mask[query]
    return apply_rigid_edit(field, mask, edit.edit)
