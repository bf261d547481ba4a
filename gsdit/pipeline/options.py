"""Option groups of the commands that load a clip, build a field and render it, as documented dataclasses.

``gsdit render``, ``gsdit generate`` and ``gsdit track`` share these groups; :mod:`gsdit.cli.options` turns
each field into one command-line option (its flag from the field name, its help from ``metadata["help"]``),
and the Python API takes the same dataclasses. Defaults live here and nowhere else.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum
from pathlib import Path

from gsdit.depth.models import DEFAULT_DEPTH_MODEL

__all__ = [
    "FieldFrom",
    "Backend",
    "ClipOptions",
    "DepthOptions",
    "FieldOptions",
    "EditOptions",
    "CameraOptions",
    "OutputOptions",
    "GenerateOptions",
    "opt",
]


class FieldFrom(str, Enum):
    """Where the pseudo 4D Gaussian field comes from."""

    depth = "depth"
    tracks = "tracks"


class Backend(str, Enum):
    """Rasterizer backend (:func:`gsdit.render.rasterize`)."""

    auto = "auto"
    cpu = "cpu"
    torch = "torch"
    gsplat = "gsplat"


OVERWRITE_HELP = (
    "Write into a folder holding files gsdit did not write (only gsdit's own files are replaced)."
)


def opt(default, help: str, *flags: str, argument: bool = False):
    """A dataclass field with its command-line help (and, optionally, its flags or argument role).

    ``default=...`` makes the field required (no default in Python, a required option on the command line).
    """
    meta = {"help": help, "flags": flags, "argument": argument}
    if default is ...:
        return field(metadata=meta)
    if isinstance(default, list):
        return field(default_factory=lambda: list(default), metadata=meta)
    return field(default=default, metadata=meta)


@dataclass(frozen=True)
class ClipOptions:
    """Which clip to read and how to cut and resize it."""

    video: Path = opt(..., "Video file, folder of frames, or RGB-D folder (7-Scenes layout).", argument=True)
    frames: int | None = opt(None, "Take at most N frames.", "--frames", "-n")
    stride: int = opt(1, "Take every STRIDE-th frame.")
    start: int = opt(0, "First source frame.")
    size: str | None = opt(None, "Resize and centre-crop to HEIGHTxWIDTH, e.g. 320x512.")
    resize_mode: str = opt("crop", "crop (keep aspect, centre crop), resize, or pad.")
    pattern: str | None = opt(None, "Glob for frame files in a folder (e.g. '*.color.jpg').")
    fps: float | None = opt(None, "Frame rate of a frame folder (default 24).")
    fov: float | None = opt(None, "Horizontal field of view in degrees (default 60).")
    intrinsics: Path | None = opt(None, "Intrinsics file (3x3 text, JSON or npy) of the source.")


@dataclass(frozen=True)
class DepthOptions:
    """Where the clip's metric depth comes from (an RGB-D folder brings its own; without either, the default
    depth model :data:`gsdit.depth.DEFAULT_DEPTH_MODEL`), and whether its holes are filled."""

    depth: str | None = opt(
        None,
        "Depth: .npy/.npz [T,H,W] metres, a folder of 16-bit PNGs, or a transformers model dir/id "
        f"(default, when the clip has no depth of its own: {DEFAULT_DEPTH_MODEL}).",
    )
    depth_scale: float | None = opt(None, "Metres per depth unit (16-bit PNG default: 0.001).")
    depth_pattern: str | None = opt(None, "Glob for depth files in a folder (default *.png).")
    median_depth: float = opt(2.0, "Median depth (m) of frame 0 for relative depth models.")
    complete_depth: bool = opt(
        True,
        "Fill pixels without a depth measurement from their neighbours (edge-aware); "
        "--no-complete-depth keeps them empty.",
    )


@dataclass(frozen=True)
class FieldOptions:
    """How the pseudo 4D Gaussian field is built."""

    field_from: FieldFrom = opt(FieldFrom.depth, "Build the field from per-frame depth or tracks.")
    tracks: Path | None = opt(None, "tracks.npz for --field-from tracks.")
    static_frame: int | None = opt(
        None, "Lift only this frame and hold it static in the world (posed clips: novel views)."
    )
    drop_occluded: bool = opt(False, "Track fields: hide points while the tracks say occluded.")
    poses: Path | None = opt(None, "Camera-to-world poses [T,4,4] (npy, txt, or *.pose.txt folder).")
    references: str | None = opt(
        None,
        "Multi-reference field: auto (greedy, where the set covers least), N (evenly spaced) or frames "
        "i,j,k; each reference is carried by its own dense tracks (--tracker), or by a posed clip's poses.",
    )
    motion: str = opt("auto", "How references move: tracks, poses (static scene) or auto (poses if posed).")
    tracker: str = opt("d3dpt", "Tracker for multi-reference track fields: d3dpt or dis.")
    sizing: str = opt(
        "adaptive",
        "Gaussian sizes: adaptive (per output camera: sharp, closed under zoom) or fixed (--scale-px).",
    )
    scale_px: float = opt(0.6, "Fixed Gaussian standard deviation in source pixels (--sizing fixed).")
    opacity: float = opt(1.0, "Gaussian opacity.")


@dataclass(frozen=True)
class EditOptions:
    """A rigid motion of a masked object (ramped over the clip)."""

    edit_mask: Path | None = opt(None, "Object mask (folder of PNGs or npy) to move rigidly.")
    edit_rotate: float = opt(0.0, "Rotate the masked object by DEG about its centroid (ramped).")
    edit_axis: str = opt("y", "Rotation axis: x, y (vertical), z (optical axis) or 'ax,ay,az'.")
    edit_translate: str = opt("0,0,0", "Translate the masked object by 'x,y,z' metres (ramped).")
    edit_start: int = opt(0, "First frame of the edit ramp.")
    edit_end: int | None = opt(None, "Last frame of the edit ramp (default: last frame).")


@dataclass(frozen=True)
class CameraOptions:
    """The new cameras: presets, files of gsdit or of other tools, or another recording's cameras."""

    trajectory: list[str] = opt(
        [],
        "Camera: a preset (arcball:left, arcball:all, dolly-zoom:0.4, ...), input, or a camera-path file "
        "(gsdit JSON or another tool's, detected by content).",
        "--trajectory",
        "-t",
    )
    from_format: str | None = opt(
        None, "Format of the --trajectory files when it cannot be detected.", "--from"
    )
    camera: str | None = opt(None, "One camera of a multi-camera file (ReCamMaster: cam01..cam10).")
    trajectory_from: Path | None = opt(
        None, "Reuse another recording's cameras (an RGB-D folder or a camera-path file), from its first."
    )
    align_scale: bool = opt(True, "Scale --trajectory-from paths to the clip's depth (docs/cameras.md).")
    export_cameras: list[str] = opt([], "Also write each camera in FORMAT beside its video (repeatable).")


@dataclass(frozen=True)
class OutputOptions:
    """Where the output folder goes and what else it holds."""

    out: Path = opt(..., "Output folder.", "--out", "-o")
    save_field: bool = opt(False, "Also write field.npz.", "--save-field")
    ply: bool = opt(False, "Also write the field at frame 0 as a 3DGS .ply (field_t0.ply).", "--ply")
    ply_sequence: bool = opt(
        False,
        "Also write every frame of the field as a 3DGS .ply: field_ply/frame_00000.ply ... and "
        "field_ply/index.json (world coordinates for a posed clip).",
        "--ply-sequence",
    )
    backend: Backend = opt(Backend.auto, "Rasterizer backend.")
    overwrite: bool = opt(False, OVERWRITE_HELP)


@dataclass(frozen=True)
class GenerateOptions:
    """GS-DiT: which weights, and how to sample."""

    dit: str = opt(..., "GS-DiT checkpoint dir or hub id (or a CogVideoX base: widened, untrained).")
    prompt: str = opt("", "Text prompt (default: empty).")
    negative_prompt: str | None = opt(None, "Negative prompt for classifier-free guidance.")
    steps: int | None = opt(
        None, "Denoising steps (default: the checkpoint's recommendation in gsdit.json, else 50)."
    )
    guidance_scale: float | None = opt(
        None,
        "CFG weight on the text; the render conditions both branches (skipped if prompt = negative prompt). "
        "Default: the checkpoint's recommendation, else 6.",
    )
    seed: int = opt(0, "Seed (camera i uses seed + i).")
    offload: str = opt("none", "CPU offload: none, model (24 GB cards, with --vae-tiling), sequential.")
    vae_tiling: bool = opt(False, "Decode the VAE in spatial tiles (lower peak memory).")
    vae_slicing: bool = opt(False, "Decode the VAE one video at a time.")
    device: str | None = opt(None, "cpu, cuda, cuda:1 (default: cuda if available).")
    dtype: str | None = opt(None, "float32, bfloat16 (default: bfloat16 on CUDA).")
    window: int | None = opt(
        None,
        "Frames per GS-DiT window, 8k+1 (default: the model's native count, e.g. 49); longer clips run in "
        "overlapping windows over the one rendered guidance video.",
    )
    overlap: int | None = opt(
        None,
        "Least overlap of consecutive windows in frames, 4m+1 (whole latent frames; default about a quarter "
        "window: 13 for 49).",
    )
    keep_covered: bool = opt(
        False,
        "Keep the render where the field covers the pixel and use GS-DiT only in the holes (feathered); "
        "the raw GS-DiT video is kept as generated_raw.mp4.",
    )
    long_mode: str = opt(
        "condition",
        "Long clips: condition (each window continues the frames before it: they are inpainted in latent "
        "space) or blend (independent windows); the overlaps are cross-faded in both.",
    )
