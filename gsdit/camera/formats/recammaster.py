"""ReCamMaster's ``camera_extrinsics.json``: ten synthetic Unreal Engine camera paths of 81 frames.

Layout: ``{"frame0".."frame80": {"cam01".."cam10": "[a b c 0] [d e f 0] [g h i 0] [tx ty tz 1] "}}``, one
Unreal row-vector matrix per value: rows 0–2 are the camera's forward, right and up axes and row 3 its
position, in Unreal's left-handed world (X forward, Y right, Z up) in centimetres. ReCamMaster's loader
(``inference_recammaster.py``) transposes it, reorders the columns [1, 2, 0, 3] (right, up, forward), negates
column 1 (up → down) and divides the position by 100: OpenCV camera axes and metres, but in the left-handed
world, so det R = −1. gsdit also negates the world's Y axis (world x forward, y left, z up, right-handed):
c2w = diag(1, −1, 1, 1) · theirs, a proper rigid pose. Their relative poses inv(c2w₀) · c2wᵢ are unchanged by
that flip, and those are what ``gsdit render`` uses (``mode="global"``, anchored to the first camera).

``ImportContext.camera`` picks one camera ("cam03", "3"); without it every camera of the file is returned,
each a trajectory named after it. ReCamMaster uses every 4th frame (81 → 21); gsdit keeps every frame of
the file, resampled geodesically to ``ImportContext.num_frames`` when that is given (21 reproduces their
frames exactly). No intrinsics are stored: the source K is kept.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from gsdit.camera.formats.base import CameraFormat, ImportContext
from gsdit.camera.formats.common import fit_length, load_json
from gsdit.camera.trajectory import RIGID_TOL, Trajectory
from gsdit.errors import InputError

__all__ = ["FORMATS", "parse_ue_matrix", "ue_to_opencv"]

_DETECT = re.compile(r'"frame\d+"\s*:\s*\{\s*"cam\d+"\s*:\s*"\s*\[')
_FRAME = re.compile(r"frame(\d+)")
_ROWS = re.compile(r"\[([^\[\]]*)\]")
_FLIP = np.diag([1.0, -1.0, 1.0, 1.0])


def _detect(path: Path, head: str) -> bool:
    return path.suffix.lower() == ".json" and '"gsdit-trajectory"' not in head and bool(_DETECT.search(head))


def parse_ue_matrix(text: object, where: str) -> np.ndarray:  # [4, 4] as stored (row-vector style)
    """One value "[a b c 0] [d e f 0] [g h i 0] [tx ty tz 1]" as a 4×4 array; one-line errors."""
    if not isinstance(text, str):
        raise InputError(
            f'{where} must be a string "[a b c 0] [d e f 0] [g h i 0] [tx ty tz 1]", got {text!r}'
        )
    rows = _ROWS.findall(text)
    rest = _ROWS.sub("", text).strip()
    if len(rows) != 4 or rest:
        raise InputError(f"{where}: expected 4 bracketed rows of 4 numbers, got {text.strip()!r}")
    try:
        M = np.array([[float(v) for v in row.split()] for row in rows], dtype=np.float64)
    except ValueError:
        raise InputError(f"{where}: expected numbers in the bracketed rows, got {text.strip()!r}") from None
    if M.shape != (4, 4):
        raise InputError(f"{where}: expected 4 bracketed rows of 4 numbers, got {text.strip()!r}")
    if not np.all(np.isfinite(M)):
        raise InputError(f"{where}: values must be finite (no nan or inf)")
    if np.abs(M[:, 3] - [0.0, 0.0, 0.0, 1.0]).max() > RIGID_TOL:
        raise InputError(f"{where}: the last number of each row must be 0, 0, 0, 1, got {M[:, 3].tolist()}")
    R = M[:3, :3]
    orth = float(np.abs(R @ R.T - np.eye(3)).max())
    det = float(np.linalg.det(R))
    if orth > RIGID_TOL or abs(det - 1.0) > RIGID_TOL:
        raise InputError(
            f"{where}: the 3×3 rotation is not a rotation (|RRᵀ − I| = {orth:.2g}, det = {det:.6g})"
        )
    return M


def ue_to_opencv(M: np.ndarray) -> np.ndarray:  # [4, 4] stored -> [4, 4] gsdit c2w (metres)
    """ReCamMaster's conversion (transpose, columns [1,2,0,3], negate column 1, /100) and the world Y flip."""
    c2w = M.T[:, [1, 2, 0, 3]].copy()
    c2w[:3, 1] *= -1.0
    c2w[:3, 3] /= 100.0
    return _FLIP @ c2w


def _camera_name(wanted: str, available: list[str], path: Path) -> str:
    name = wanted.strip()
    digits = name[3:] if name.lower().startswith("cam") else name
    if digits.isdigit():
        name = f"cam{int(digits):02d}"
    if name not in available:
        raise InputError(f"{path}: no camera {wanted!r}; it holds {', '.join(available)}")
    return name


def _read(path: Path, ctx: ImportContext) -> list[Trajectory]:
    data = load_json(path)
    if not isinstance(data, dict) or not data:
        raise InputError(f'{path}: expected an object {{"frame0": {{"cam01": "[...] ..."}}, ...}}')
    frames: dict[int, dict] = {}
    for key, value in data.items():
        m = _FRAME.fullmatch(key)
        if m is None:
            raise InputError(f'{path}: unexpected key {key!r} (expected "frame0", "frame1", ...)')
        if not isinstance(value, dict) or not value:
            raise InputError(f'{path}: {key} must be an object {{"cam01": "[...] ...", ...}}')
        frames[int(m.group(1))] = value
    n = len(frames)
    missing = sorted(set(range(n)) - set(frames))
    if missing:
        raise InputError(f"{path}: frame{missing[0]} is missing (frames must be frame0..frame{n - 1})")
    cams = sorted(frames[0])
    if ctx.camera is not None:
        cams = [_camera_name(ctx.camera, cams, path)]
    out = []
    for cam in cams:
        poses = []
        for t in range(n):
            if cam not in frames[t]:
                raise InputError(f"{path}: frame{t} has no {cam}")
            poses.append(ue_to_opencv(parse_ue_matrix(frames[t][cam], f"{path}: frame{t}.{cam}")))
        out.append(fit_length(Trajectory(np.stack(poses), None, None, "global", cam), ctx.num_frames))
    return out


FORMATS = [
    CameraFormat(
        name="recammaster",
        description="ReCamMaster camera_extrinsics.json (10 Unreal cameras in cm; --camera camNN picks one)",
        suffixes=(".json",),
        detect=_detect,
        read=_read,
    )
]
