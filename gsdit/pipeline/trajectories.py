"""The cameras of a command: every ``--trajectory`` (presets, camera-path files of gsdit or of other tools,
``input``) and ``--trajectory-from`` (another recording's cameras) for one clip.

Rules (docs/cameras.md):

- a ``--trajectory`` that names an existing file is read by :func:`gsdit.camera.formats.read_cameras`
  (format by content, or ``--from``); a file of another tool holds poses in a world of its own, so its
  cameras become offsets from its first camera (relative mode: the first camera is the source camera);
  gsdit's own JSON is taken as it is (a global one needs a posed clip), and so is a NeoVerse file (its
  world is the first source camera already); ``das:"trans 0 0 0.5; rot y 20"`` is a Diffusion-as-Shader
  motion string;
- a path with another number of frames than the clip (and no re-timing) is resampled to the clip's length
  along the path (:meth:`~gsdit.camera.trajectory.Trajectory.resample`);
- ``--trajectory-from`` takes an RGB-D folder or a camera-path file, makes its cameras relative to its
  first camera and, unless ``--no-align-scale``, scales their translation by d0 / s_rec: d0 is the clip's
  subject depth (:func:`subject_depth` of frame 0) and s_rec the recording's own — the subject depth of its
  first depth frame, or, for a file without depth, the depth along the first camera's axis of the point
  nearest to every camera's optical axis (where the cameras look); a path whose axes do not converge
  (no rotation) is not scaled, and a warning says so.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gsdit.camera import Trajectory, apply_retime, expand_spec, make_trajectory, split_retime
from gsdit.camera.formats import (
    ImportContext,
    anchor_to_first,
    detect_format,
    get_format,
)
from gsdit.camera.formats.das import parse_das
from gsdit.camera.moves import is_moves_file
from gsdit.camera.se3 import invert_se3
from gsdit.core.depth import valid_depth
from gsdit.errors import InputError
from gsdit.io.clip import Clip
from gsdit.io.rgbd import is_rgbd_folder, load_rgbd_folder
from gsdit.pipeline.options import CameraOptions

__all__ = [
    "Shot",
    "subject_depth",
    "build_trajectories",
    "trajectories_for",
    "read_trajectory_file",
    "recording_cameras",
    "focus_depth",
]

log = logging.getLogger(__name__)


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


@dataclass(frozen=True)
class Shot:
    """What the cameras are made for: a clip's length, camera and subject (or numbers given by hand)."""

    num_frames: int
    K: np.ndarray  # [3, 3]
    width: int
    height: int
    subject_depth: float | None = None  # metres; None: unknown (a preset that needs it says so)
    c2w: np.ndarray | None = None  # [T, 4, 4] the clip's own cameras (posed clips)

    @classmethod
    def of(cls, clip: Clip) -> Shot:
        d0 = None
        if clip.depth is not None:
            try:
                d0 = subject_depth(clip.depth[0])
            except InputError:
                pass  # a preset that needs it says so
        return cls(clip.num_frames, clip.K, clip.width, clip.height, d0, clip.c2w)


def _fit_length(traj: Trajectory, num_frames: int) -> Trajectory:
    if len(traj) == num_frames or traj.time is not None:
        return traj
    log.info("camera %s: %d frames resampled to the clip's %d", traj.name, len(traj), num_frames)
    return traj.resample(num_frames)


def read_trajectory_file(
    path: Path, shot: Shot | None, opts: CameraOptions, keep_world: bool = False
) -> list[Trajectory]:
    """The cameras of one camera-path file, ready for ``shot`` (module docstring); without a shot (file
    conversion) the file's own frame count and intrinsics are kept. ``keep_world``: no anchoring."""
    fmt = get_format(opts.from_format) if opts.from_format is not None else detect_format(path)
    ctx = ImportContext(camera=opts.camera)
    if shot is not None:
        ctx = ImportContext(shot.num_frames, shot.width, shot.height, shot.K, shot.subject_depth, opts.camera)
    trajs = fmt.read(path, ctx)
    if not trajs:
        raise InputError(f"{path}: holds no camera path")
    if fmt.name == "neoverse":  # its world is the first source camera: offsets from it, as they are
        trajs = [
            Trajectory(t.c2w, t.K, t.time, "relative", t.name) if t.mode == "global" else t for t in trajs
        ]
    elif fmt.name not in ("gsdit", "gsdit-moves") and not keep_world:
        trajs = [anchor_to_first(t) for t in trajs]
    return trajs if shot is None else [_fit_length(t, shot.num_frames) for t in trajs]


def focus_depth(c2w: np.ndarray) -> float | None:  # c2w [T, 4, 4] relative to the first camera
    """Depth along the first camera's axis of the point nearest (least squares) to every optical axis;
    None when the axes do not converge (too little rotation) or meet behind the first camera."""
    origins, dirs = c2w[:, :3, 3], c2w[:, :3, 2]
    dirs = dirs / np.linalg.norm(dirs, axis=1, keepdims=True)
    A = np.zeros((3, 3))
    b = np.zeros(3)
    for o, d in zip(origins, dirs, strict=True):
        P = np.eye(3) - np.outer(d, d)
        A += P
        b += P @ o
    w = np.linalg.eigvalsh(A)
    if w[0] < 1e-3 * len(c2w):  # axes (nearly) parallel: no point where they meet
        return None
    p = np.linalg.solve(A, b)
    return float(p[2]) if p[2] > 1e-6 else None


def recording_cameras(path: Path, shot: Shot, opts: CameraOptions) -> Trajectory:
    """Another recording's cameras as offsets from its first, scaled to this clip (module docstring)."""
    path = Path(path)
    if not path.exists():
        raise InputError(f"--trajectory-from not found: {path}")
    if path.is_dir():
        if not is_rgbd_folder(path):
            raise InputError(
                f"--trajectory-from {path}: a folder must be an RGB-D recording (7-Scenes layout)"
            )
        rec = load_rgbd_folder(path, max_frames=None)
        c2w, rec_scale = rec.c2w, subject_depth(rec.depth[0])
    else:
        trajs = read_trajectory_file(path, shot, opts)
        if len(trajs) != 1:
            raise InputError(f"--trajectory-from {path} holds {len(trajs)} cameras: pick one with --camera")
        c2w, rec_scale = trajs[0].c2w, None
    rel = invert_se3(c2w[0])[None] @ c2w
    d0 = shot.subject_depth
    if opts.align_scale:
        if d0 is None:
            raise InputError(
                "--trajectory-from scales the path to the clip's depth: pass --depth, or --no-align-scale"
            )
        rec_scale = rec_scale if rec_scale is not None else focus_depth(rel)
        if rec_scale is None:
            log.warning(
                "--trajectory-from %s: its cameras do not look at one place; path not scaled", path.name
            )
        else:
            rel[:, :3, 3] *= d0 / rec_scale
            log.info(
                "--trajectory-from %s: translation scaled by %.3g (d0 %.3g m)", path.name, d0 / rec_scale, d0
            )
    return _fit_length(Trajectory(rel, name=f"from-{path.stem}"), shot.num_frames)


def build_trajectories(opts: CameraOptions, clip: Clip) -> list[Trajectory]:
    """Every camera of ``opts`` for ``clip``, in the order given (``--trajectory-from`` last)."""
    return trajectories_for(opts, Shot.of(clip))


def trajectories_for(opts: CameraOptions, shot: Shot) -> list[Trajectory]:
    """Every camera of ``opts`` for ``shot`` (a clip's, or numbers given by hand as in ``preview``)."""
    if not opts.trajectory and opts.trajectory_from is None:
        raise InputError("pass at least one --trajectory (a preset such as arcball:left, input, or a file)")
    out: list[Trajectory] = []
    specs = [one for spec in opts.trajectory for one in expand_spec(spec)]  # arcball:all -> 8 cameras
    for spec in specs:
        camera, retime = split_retime(spec)
        if camera == "input":
            if shot.c2w is None:
                raise InputError("--trajectory input needs a posed clip (an RGB-D folder or --poses)")
            traj = Trajectory(c2w=shot.c2w.copy(), mode="global", name="input")
            out.append(apply_retime(traj, retime, shot.num_frames))
        elif camera.startswith("das:"):  # a Diffusion-as-Shader motion string
            out.append(
                apply_retime(parse_das(camera[4:].strip("\"' "), shot.num_frames), retime, shot.num_frames)
            )
        elif Path(camera).is_file() and not is_moves_file(Path(camera)):
            trajs = read_trajectory_file(Path(camera), shot, opts)
            out += [apply_retime(t, retime, shot.num_frames) for t in trajs]
        else:  # presets, keyframed moves and gsdit-moves files, re-timing included
            T, K, W, H = shot.num_frames, shot.K, shot.width, shot.height
            out.append(make_trajectory(spec, T, K, W, H, subject_depth=shot.subject_depth))
    if opts.trajectory_from is not None:
        out.append(recording_cameras(opts.trajectory_from, shot, opts))
    return out
