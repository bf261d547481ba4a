"""The cameras of a command: every ``--trajectory`` (presets, files, or ``input``) for one clip."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from gsdit.camera import Trajectory, make_trajectory
from gsdit.core.depth import valid_depth
from gsdit.errors import InputError
from gsdit.io.clip import Clip

__all__ = ["subject_depth", "build_trajectories", "needs_subject_depth"]

# Presets whose geometry depends on the subject's depth (the others ignore it).
_SUBJECT_PRESETS = ("dolly-zoom",)


def subject_depth(depth: np.ndarray) -> float:  # depth [H, W]
    """The depth of the subject: the median valid depth of the central third of the frame (else of all)."""
    H, W = depth.shape
    centre = depth[H // 3 : H - H // 3, W // 3 : W - W // 3]
    valid = centre[valid_depth(centre)]
    if valid.size == 0:
        valid = depth[valid_depth(depth)]
    if valid.size == 0:
        raise InputError("depth has no valid value in frame 0 to place the subject")
    return float(np.median(valid))


def needs_subject_depth(spec: str) -> bool:
    return spec.split(":", 1)[0] in _SUBJECT_PRESETS


def build_trajectories(specs: Sequence[str], clip: Clip) -> list[Trajectory]:
    """One trajectory per spec: a preset, a trajectory.json, or ``input`` (the clip's own cameras)."""
    if not specs:
        raise InputError("pass at least one --trajectory (a preset such as arcball:left, input, or a JSON)")
    d0 = None
    if clip.depth is not None and any(needs_subject_depth(s) for s in specs):
        try:
            d0 = subject_depth(clip.depth[0])
        except InputError as e:
            bad = next(s for s in specs if needs_subject_depth(s))
            raise InputError(f"--trajectory {bad}: {e}") from None
    out = []
    for spec in specs:
        if spec == "input":
            if clip.c2w is None:
                raise InputError("--trajectory input needs a posed clip (an RGB-D folder or --poses)")
            out.append(Trajectory(c2w=clip.c2w.copy(), mode="global", name="input"))
            continue
        out.append(make_trajectory(spec, clip.num_frames, clip.K, clip.width, clip.height, subject_depth=d0))
    return out
