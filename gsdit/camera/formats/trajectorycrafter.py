"""TrajectoryCrafter's and ViewCrafter's ``traj.txt``: three lines of numbers, camera moves on a sphere.

Both files hold three lines of whitespace-separated numbers, each line resampled to the clip length
(:func:`resample_line`: more than 3 values → scipy's cubic smoothing ``UnivariateSpline`` with its default
smoothing and the end values pinned, else linear), but the two tools read them differently, so a file
cannot be told apart by its content: both detectors claim a ``.txt`` of exactly three lines of numbers, and
detection then answers "could be any of trajectorycrafter, viewcrafter; pass --from".

**TrajectoryCrafter** (``demo.py`` ``get_poses``, ``models/utils.py`` ``sphere2pose``/``generate_traj_txt``):
line 1 θ (degrees, + moves the camera up), line 2 φ (degrees, + right), line 3 r (× radius, + forward); the
radius is the depth at the centre pixel × ``--radius_scale`` (1.0). Their matrices P = T_z(radius) · Ry(φ) ·
Rx(θ) · T_z(−r) · diag(−1, 1, −1) are used by their warper as world→camera (points go X₂ = P_t · P_s⁻¹ · X₁,
P_s the anchor frame 0), so the diag(−1, 1, −1) world convention cancels and the new camera in the source
camera's OpenCV frame is c2w[t] = S₀ · S_t⁻¹ with S = T_z(radius) · Ry(φ) · Rx(θ) · T_z(−r): an orbit about
the point (0, 0, radius) in front of the camera, r moving along the source camera's optical axis. r is scaled
by the radius *before* the spline, as they do. Their cap of the radius at 5 is in the units of their
DepthCrafter depth (10000 / (3900 · normalised disparity), not metres) and is not applied here.

**ViewCrafter** (``viewcrafter.py`` ``nvs_single_view``, ``utils/pvd_utils.py`` ``world_point_to_obj``,
``sphere2pose``, ``generate_traj_txt``): line 1 d_φ (degrees, + right), line 2 d_θ (degrees, − up), line 3 d_r
(× the anchor camera's z in their object frame, − forward), resampled to ``--video_length`` (25). Their
cameras are true OpenCV c2w in an object frame O = [Rx(180° − elevation), (0, 0, radius)] (elevation 5° by
default, radius = centre depth × ``--center_scale`` 1.0); the anchor is A = O⁻¹ and frame t is
Ry(φ) · Rx(θ) · T_z(d_r · A[2,3]) · A, so c2w[t] = O · Ry(φ) · Rx(θ) · T_z(d_r · radius · cos(elevation)) ·
O⁻¹.
Here the raw values are splined and then scaled, the opposite order of TrajectoryCrafter.

Both give relative trajectories that keep the source K (their K is that of the source view). The radius
comes from ``ImportContext.subject_depth`` (metres, the depth at the centre pixel of the first frame).
"""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np
from scipy.interpolate import UnivariateSpline

from gsdit.camera.formats.base import CameraFormat, ImportContext, read_text
from gsdit.camera.formats.common import fits_head, rot4, trans4
from gsdit.camera.se3 import invert_se3
from gsdit.camera.trajectory import Trajectory
from gsdit.errors import InputError

__all__ = [
    "FORMATS",
    "TC_RADIUS_SCALE",
    "TC_NUM_FRAMES",
    "VC_CENTER_SCALE",
    "VC_ELEVATION_DEG",
    "VC_NUM_FRAMES",
    "parse_traj_txt",
    "resample_line",
    "trajectorycrafter_poses",
    "viewcrafter_poses",
]

TC_RADIUS_SCALE = 1.0  # TrajectoryCrafter --radius_scale default
TC_NUM_FRAMES = 49  # TrajectoryCrafter --video_length default
VC_CENTER_SCALE = 1.0  # ViewCrafter --center_scale default
VC_ELEVATION_DEG = 5.0  # ViewCrafter --elevation default
VC_NUM_FRAMES = 25  # ViewCrafter --video_length default


def _numbers(line: str) -> list[float] | None:
    try:
        values = [float(v) for v in line.split()]
    except ValueError:
        return None
    return values or None


def _is_traj_txt(path: Path, head: str) -> bool:
    """A ``.txt`` of exactly three non-blank lines of numbers (the whole file fits in the head)."""
    if path.suffix.lower() != ".txt" or not fits_head(path):
        return False
    lines = [line for line in head.splitlines() if line.strip()]
    return len(lines) == 3 and all(_numbers(line) is not None for line in lines)


def parse_traj_txt(text: str, where: str) -> list[list[float]]:
    """The three lines of finite numbers of a traj.txt (blank lines ignored); one-line errors otherwise."""
    lines = [(n, line) for n, line in enumerate(text.splitlines(), 1) if line.strip()]
    if len(lines) != 3:
        raise InputError(f"{where}: expected 3 lines of numbers, got {len(lines)} non-blank lines")
    out = []
    for n, line in lines:
        values = _numbers(line)
        if values is None:
            raise InputError(f"{where}: line {n}: expected numbers separated by spaces, got {line.strip()!r}")
        if not all(math.isfinite(v) for v in values):
            raise InputError(f"{where}: line {n}: values must be finite (no nan or inf)")
        if len(values) < 2:
            raise InputError(f"{where}: line {n}: needs at least 2 values (start and end), got 1")
        out.append(values)
    return out


def resample_line(values: list[float], num_frames: int) -> np.ndarray:  # [num_frames]
    """One line of a traj.txt at ``num_frames`` samples of u ∈ [0, 1], as both tools resample it.

    More than 3 values: ``UnivariateSpline(u, values, k=3)`` with scipy's default smoothing (s = number of
    values: a smoothing, not an interpolating spline), then the first and last samples set to the first and
    last values. Otherwise: linear interpolation.
    """
    v = np.asarray(values, dtype=np.float64)
    u = np.linspace(0.0, 1.0, len(v))
    un = np.linspace(0.0, 1.0, num_frames)
    if len(v) <= 3:
        return np.interp(un, u, v)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        out = UnivariateSpline(u, v, k=3)(un)
    out[0], out[-1] = v[0], v[-1]
    return out


def trajectorycrafter_poses(
    theta: np.ndarray,  # [T] degrees
    phi: np.ndarray,  # [T] degrees
    r: np.ndarray,  # [T] already × radius
    radius: float,
) -> np.ndarray:  # [T, 4, 4] relative c2w (OpenCV, source camera = frame 0 of the path)
    """TrajectoryCrafter's camera of each frame in the source camera's frame: S₀ · S_t⁻¹ (module doc)."""
    S = np.stack(
        [
            trans4(0, 0, radius) @ rot4("y", p) @ rot4("x", t) @ trans4(0, 0, -d)
            for t, p, d in zip(theta, phi, r, strict=True)
        ]
    )
    return S[0][None] @ invert_se3(S)


def viewcrafter_poses(
    phi: np.ndarray,  # [T] degrees
    theta: np.ndarray,  # [T] degrees
    d_r: np.ndarray,  # [T] fractions of the radius
    radius: float,
    elevation_deg: float = VC_ELEVATION_DEG,
) -> np.ndarray:  # [T, 4, 4] relative c2w (OpenCV, source camera = the reference view)
    """ViewCrafter's camera of each frame in the reference camera's frame: O · Ry · Rx · T_z · O⁻¹."""
    O = rot4("x", -(180.0 - elevation_deg))  # their R = [[1,0,0],[0,c,s],[0,−s,c]] is Rx(−angle)
    O[2, 3] = radius
    A = invert_se3(O)
    z = A[2, 3]  # radius · cos(elevation)
    cams = np.stack(
        [
            rot4("y", p) @ rot4("x", t) @ trans4(0, 0, d * z) @ A
            for p, t, d in zip(phi, theta, d_r, strict=True)
        ]
    )
    return O[None] @ cams


def _radius(path: Path, ctx: ImportContext, tool: str, scale: float) -> float:
    d = ctx.subject_depth
    if d is None:
        raise InputError(
            f"{path}: a {tool} traj.txt moves the camera in units of the subject's depth; "
            "it needs the clip's depth (no subject depth given)"
        )
    if not (isinstance(d, int | float) and math.isfinite(d) and d > 0):
        raise InputError(f"{path}: subject depth must be a finite positive number of metres, got {d!r}")
    return float(d) * scale


def _frames(path: Path, ctx: ImportContext, default: int) -> int:
    n = default if ctx.num_frames is None else ctx.num_frames
    if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 2:
        raise InputError(f"{path}: a traj.txt path needs at least 2 frames, got {n!r}")
    return int(n)


def _read_trajectorycrafter(path: Path, ctx: ImportContext) -> list[Trajectory]:
    theta, phi, r = parse_traj_txt(read_text(path), str(path))
    radius = _radius(path, ctx, "TrajectoryCrafter", TC_RADIUS_SCALE)
    n = _frames(path, ctx, TC_NUM_FRAMES)
    r_scaled = [v * radius for v in r]  # scaled before the spline, as demo.py does
    poses = trajectorycrafter_poses(
        resample_line(theta, n), resample_line(phi, n), resample_line(r_scaled, n), radius
    )
    return [Trajectory(poses, None, None, "relative", path.stem)]


def _read_viewcrafter(path: Path, ctx: ImportContext) -> list[Trajectory]:
    phi, theta, d_r = parse_traj_txt(read_text(path), str(path))
    radius = _radius(path, ctx, "ViewCrafter", VC_CENTER_SCALE)
    n = _frames(path, ctx, VC_NUM_FRAMES)
    poses = viewcrafter_poses(resample_line(phi, n), resample_line(theta, n), resample_line(d_r, n), radius)
    return [Trajectory(poses, None, None, "relative", path.stem)]


FORMATS = [
    CameraFormat(
        name="trajectorycrafter",
        description="TrajectoryCrafter traj.txt (θ up, φ right, r forward × subject depth; needs --from)",
        suffixes=(".txt",),
        detect=_is_traj_txt,
        read=_read_trajectorycrafter,
    ),
    CameraFormat(
        name="viewcrafter",
        description="ViewCrafter traj.txt (d_φ right, d_θ down, d_r backward × subject depth; needs --from)",
        suffixes=(".txt",),
        detect=_is_traj_txt,
        read=_read_viewcrafter,
    ),
]
