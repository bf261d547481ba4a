"""Pseudo 4D Gaussian fields: build (from depth or tracks), edit, save, export, render."""

from gsdit.field.builders import DEFAULT_SCALE_PX, from_depth, from_reference_frame, from_tracks
from gsdit.field.edit import RigidEdit, apply_rigid_edit
from gsdit.field.export import export_ply_sequence
from gsdit.field.field import FrameGaussians, PseudoGaussianField, load_field, save_field
from gsdit.field.ply import export_ply, read_ply
from gsdit.field.render import RenderedVideo, render_field

__all__ = [
    "DEFAULT_SCALE_PX",
    "FrameGaussians",
    "PseudoGaussianField",
    "RenderedVideo",
    "RigidEdit",
    "apply_rigid_edit",
    "export_ply",
    "export_ply_sequence",
    "from_depth",
    "from_reference_frame",
    "from_tracks",
    "load_field",
    "read_ply",
    "render_field",
    "save_field",
]
