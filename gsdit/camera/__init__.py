"""Cameras: pinhole intrinsics, SE(3) helpers, trajectories (presets and trajectory.json), previews.

Conventions (DESIGN.md): OpenCV axes (x right, y down, z forward), 4×4 float64 camera-to-world poses,
continuous pixel coordinates with a centred principal point at (W/2, H/2).
"""

from gsdit.camera.intrinsics import (
    DEFAULT_FOV_DEG,
    K_from_fov,
    crop_K,
    default_K,
    fov_from_K,
    load_K,
    pixel_grid,
    scale_K,
    unproject,
    validate_K,
)
from gsdit.camera.presets import (
    ARCBALL_DIRECTIONS,
    ARCBALL_PIVOT,
    arcball,
    dolly_zoom,
    make_trajectory,
    orbit,
    static,
    zoom,
)
from gsdit.camera.preview import preview_trajectory
from gsdit.camera.se3 import (
    interpolate_se3,
    invert_se3,
    is_rigid,
    look_at,
    rotation_about_axis,
    transform_points,
)
from gsdit.camera.trajectory import Trajectory, load_trajectory, save_trajectory, validate_trajectory

__all__ = [
    "pixel_grid",
    "unproject",
    "DEFAULT_FOV_DEG",
    "K_from_fov",
    "default_K",
    "fov_from_K",
    "scale_K",
    "crop_K",
    "load_K",
    "validate_K",
    "look_at",
    "rotation_about_axis",
    "is_rigid",
    "invert_se3",
    "transform_points",
    "interpolate_se3",
    "Trajectory",
    "save_trajectory",
    "load_trajectory",
    "validate_trajectory",
    "ARCBALL_DIRECTIONS",
    "ARCBALL_PIVOT",
    "arcball",
    "orbit",
    "dolly_zoom",
    "zoom",
    "static",
    "make_trajectory",
    "preview_trajectory",
]
