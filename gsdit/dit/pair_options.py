"""The options of ``gsdit dit pairs`` (:class:`PairOptions`) and their checks that need no file.

Cheap to import (no torch, no numba): the CLI builds its options from :class:`PairOptions` at import time,
and :func:`check_pair_options` runs before any clip is read or anything is written.
"""

from __future__ import annotations

from dataclasses import dataclass

from gsdit.depth.models import DEFAULT_DEPTH_MODEL
from gsdit.dit.checks import check_frames, check_size
from gsdit.errors import InputError
from gsdit.pipeline.options import Backend, FieldFrom, FieldOptions, opt
from gsdit.pipeline.sizes import parse_size

__all__ = ["PairOptions", "check_pairs_options", "check_pair_options", "pair_field_options", "PAIR_FORMAT"]

PAIR_FORMAT = "gsdit-dit-pair"
"""``format`` of every ``pair.json``."""


@dataclass(frozen=True)
class PairOptions:
    """How training pairs are made: frames and size (every pair), and for the user's clips the field, the
    tracker and the depth. Library callers give ``size=None`` to keep each clip's own size."""

    frames: int = opt(49, "Frames per pair (8k+1: 9, 17, 49, ...).")
    size: str | None = opt(
        "320x512", "HEIGHTxWIDTH, positive multiples of 16 (clips are resized and cropped)."
    )
    field_from: FieldFrom = opt(
        FieldFrom.tracks,
        "tracks: the field of frame 0's dense 3D tracks, so content unseen in frame 0 is a hole (the "
        "paper's pairs; synthetic: exact tracks, clips: --tracker or NAME/tracks.npz); depth: per-frame "
        "depth lifting (the guidance is the video itself, no holes).",
    )
    references: str | None = opt(
        None,
        "Clips: a multi-reference field instead of frame 0 alone (auto, N or frames i,j,k), each reference "
        "carried by its own tracks: fewer holes.",
    )
    tracker: str = opt("d3dpt", "Clips: the dense 3D tracker, d3dpt (the shipped D3D-PT) or dis.")
    drop_occluded: bool = opt(False, "Hide track points while the tracks say occluded (default: keep them).")
    depth: str | None = opt(
        None,
        "Clips without NAME/depth.npz|npy: a transformers depth model dir or hub id "
        f"(default {DEFAULT_DEPTH_MODEL}).",
    )
    median_depth: float = opt(2.0, "Median depth (m) of frame 0 for relative depth models.")
    complete_depth: bool = opt(True, "Fill pixels without depth from their neighbours (as gsdit render).")
    sizing: str = opt("adaptive", "Gaussian sizes: adaptive (as gsdit render) or fixed.")
    backend: Backend = opt(Backend.auto, "Rasterizer backend.")

    def __post_init__(self) -> None:
        # Library callers may pass the enum values as strings ("depth", "cpu").
        for name, kind in (("field_from", FieldFrom), ("backend", Backend)):
            value = getattr(self, name)
            if not isinstance(value, kind):
                try:
                    object.__setattr__(self, name, kind(value))
                except ValueError:
                    choices = ", ".join(k.value for k in kind)
                    raise InputError(
                        f"--{name.replace('_', '-')} must be one of {choices}, got {value!r}"
                    ) from None

    @property
    def hw(self) -> tuple[int, int] | None:
        """``size`` as (height, width), or None."""
        return parse_size(self.size, "--size")


def check_pairs_options(frames: int, size: tuple[int, int] | None) -> None:
    """What training will accept, before a pair is rendered: 8k+1 ``frames``, ``size`` (H, W) positive
    multiples of 16 (None: each clip's own size, checked when it is read)."""
    check_frames(frames, "--frames")
    if size is not None:
        check_size(size[0], size[1], "--size")


def pair_field_options(opts: PairOptions, tracks_file=None) -> FieldOptions:
    """The :class:`~gsdit.pipeline.options.FieldOptions` of a clip's field: frame 0's tracks (the tracker's,
    as a one-reference field ``references="1"``, or ``tracks_file``), the multi-reference field of
    ``opts.references``, or per-frame depth lifting."""
    common = dict(drop_occluded=opts.drop_occluded, sizing=opts.sizing, tracker=opts.tracker, motion="tracks")
    if opts.field_from is FieldFrom.depth:
        return FieldOptions(field_from=FieldFrom.depth, **common)
    if tracks_file is not None and opts.references is None:
        return FieldOptions(field_from=FieldFrom.tracks, tracks=tracks_file, **common)
    return FieldOptions(references=opts.references or "1", **common)


def check_pair_options(opts: PairOptions) -> None:
    """Every option that needs no file, in the words of the CLI flags (before anything is read)."""
    from gsdit.pipeline.field import check_field_options  # noqa: PLC0415 - the field code, only here

    check_pairs_options(opts.frames, opts.hw)
    if opts.references is not None and opts.field_from is FieldFrom.depth:
        raise InputError("--references builds a track field: it does not go with --field-from depth")
    if not (opts.median_depth > 0 and opts.median_depth < float("inf")):
        raise InputError(f"--median-depth must be a positive number of metres, got {opts.median_depth}")
    check_field_options(pair_field_options(opts))
