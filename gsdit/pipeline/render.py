"""``render``: one pseudo 4D Gaussian field of a clip rendered along every camera into an output folder.

The steps, in the order they fail: (1) everything that needs no file (options, the output location, the
default depth model when the clip has no depth and no ``--depth`` is given), (2) the clip, its poses and the
edit, (3) depth (and its completion), (4) the cameras, (5) the field and the edit, (6) the renders and the
output folder (:func:`gsdit.pipeline.reshoot.reshoot`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from gsdit.depth import DepthModel
from gsdit.field import PseudoGaussianField, export_ply, export_ply_sequence, save_field
from gsdit.io.clip import Clip
from gsdit.pipeline.field import build_field, check_field_options, prepare_edit
from gsdit.pipeline.options import (
    CameraOptions,
    ClipOptions,
    DepthOptions,
    EditOptions,
    FieldFrom,
    FieldOptions,
    OutputOptions,
)
from gsdit.pipeline.outputs import check_output_dir
from gsdit.pipeline.references import check_reference_clip
from gsdit.pipeline.reshoot import ReshootResult, check_export_formats, check_trajectories, reshoot
from gsdit.pipeline.sizes import check_frames
from gsdit.pipeline.source import default_depth_model, input_paths, load_source, with_depth, with_poses
from gsdit.pipeline.trajectories import build_trajectories

__all__ = ["RenderJob", "render"]


@dataclass(frozen=True)
class RenderJob:
    """What :func:`render` made: the clip as rendered (with its depth), the field, and the output folder."""

    clip: Clip
    field: PseudoGaussianField
    result: ReshootResult


def _inputs(
    clip: ClipOptions, depth: DepthOptions, fld: FieldOptions, edit: EditOptions, cams: CameraOptions
):
    files = [t for t in cams.trajectory if Path(t).is_file()]
    return input_paths(
        clip.video,
        clip.intrinsics,
        depth.depth,
        fld.tracks,
        fld.poses,
        edit.edit_mask,
        cams.trajectory_from,
        *files,
    )


def render(
    clip_opts: ClipOptions,
    depth_opts: DepthOptions,
    field_opts: FieldOptions,
    edit_opts: EditOptions,
    cam_opts: CameraOptions,
    out: OutputOptions,
    progress=None,  # a rich.progress.Progress, or None
    check_clip: Callable[[Clip], None] | None = None,
    depth_model: DepthModel | None = None,
) -> RenderJob:
    """Render one pseudo 4D Gaussian field of the clip along every camera of ``cam_opts`` (multi-camera
    shooting).

    ``check_clip`` is called on the loaded clip before any heavy work (e.g. GS-DiT's frame-count rule).
    ``depth_model``: the default depth model when the caller loaded it already (:func:`gsdit.pipeline.source.
    default_depth_model`); else render loads it where needed.
    """
    # 1. What needs no file: options and the output location.
    check_frames(clip_opts.frames)
    check_field_options(field_opts)
    check_export_formats(cam_opts.export_cameras)
    inputs = _inputs(clip_opts, depth_opts, field_opts, edit_opts, cam_opts)
    check_output_dir(out.out, out.overwrite, inputs)
    needs_depth = field_opts.field_from is FieldFrom.depth
    model = depth_model or default_depth_model(clip_opts, depth_opts, needs_depth)
    # 2. The clip: frames, K, optional poses and sensor depth; the edit is checked against it.
    clip = with_poses(load_source(clip_opts), field_opts.poses)
    if check_clip is not None:
        check_clip(clip)
    check_reference_clip(clip, field_opts)  # frames in the clip, poses for --motion poses: before depth
    edit = prepare_edit(clip, edit_opts)
    # 3. Depth: files, a model, the clip's own sensor depth, or the default model; holes completed.
    clip = with_depth(clip, depth_opts, progress=progress is not None, model=model)
    # 4. The cameras, validated before rendering.
    trajs = build_trajectories(cam_opts, clip)
    check_trajectories(clip, trajs)
    # 5. The field (and the edit).
    field = build_field(clip, field_opts, edit, progress=progress)

    def extras(tmp: Path) -> None:
        if out.save_field:
            save_field(field, tmp / "field.npz")
        if out.ply:
            export_ply(field, tmp / "field_t0.ply", t=0)
        if out.ply_sequence:
            posed = clip.c2w is not None and len(clip.c2w) == field.num_frames
            export_ply_sequence(field, tmp / "field_ply", c2w=clip.c2w if posed else None, fps=clip.fps)

    # 6. Render every camera and write the output folder.
    result = reshoot(
        clip,
        field,
        trajs,
        out.out,
        backend=out.backend.value,
        progress=progress,
        overwrite=out.overwrite,
        extra_outputs=extras,
        inputs=inputs,
        export_cameras=cam_opts.export_cameras,
        sizing=field_opts.sizing,
    )
    return RenderJob(clip, field, result)
