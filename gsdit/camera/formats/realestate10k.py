"""RealEstate10K / CameraCtrl pose ``.txt``, in and out (format ``realestate10k``).

Layout (as CameraCtrl's ``cameractrl/data/dataset.py`` ``Camera`` and ``inference.py`` read it): line 1
is the video's URL and is skipped; every following line holds 19 numbers::

    timestamp_us  fx fy cx cy  0 0  r11 r12 r13 t1  r21 r22 r23 t2  r31 r32 r33 t3

with fx, cx divided by the image width and fy, cy by its height, two unused values, and the 3×4
**world-to-camera** matrix row-major, OpenCV axes (CameraCtrl builds rays as ((x−cx)/fx, (y−cy)/fy, 1)
from pixel centres at +0.5, so cx, cy are continuous coordinates, as gsdit's: no half-pixel shift).

Reading: ``c2w = inv(w2c)`` as stored, ``mode="global"`` (the poses live in the SLAM world of the video;
``anchor_to_first`` makes them offsets from the first camera as CameraCtrl's ``get_relative_pose``
does). K is in pixels of the clip (``ctx.width × ctx.height``); without a clip size, of the file's
original size: :data:`ORIGINAL_SIZE` = 1280×720 (CameraCtrl's ``--original_pose_width/height``
defaults, the RealEstate10K videos' 16:9), or the size a gsdit-written file names. When the clip's
aspect ratio differs from the original's, CameraCtrl's rule keeps square pixels: the focal length
along the longer relative side is rescaled (fit the other side, centre-crop), the principal point
stays normalised. Timestamps are capture times and give no ``time`` (no re-timing), except in a file
gsdit wrote from a re-timed trajectory (below).

Writing: the inverse, one line per frame, numbers at full precision, timestamps
``round(s · 10⁶ / fps)`` µs with s the frame's source time (``time[t]``, else t). Line 1 is a harmless
URL that carries what the numbers cannot::

    https://gsdit.invalid/trajectory?name=orbit&mode=relative&size=640x480&fps=24&retimed=1

(``.invalid`` is a reserved domain; other readers skip line 1). ``retimed=1`` means the timestamps are
the frames' source times, so the reader gives ``time = timestamp · fps / 10⁶`` back (to 1 µs, i.e.
within fps/2·10⁶ frames). K needs no skew (the format has none).
"""

from __future__ import annotations

import math
import urllib.parse
from pathlib import Path

import numpy as np

from gsdit.camera.formats.base import CameraFormat, ExportContext, ImportContext, read_text
from gsdit.camera.formats.common import check_rigid, clip_size, export_setup
from gsdit.camera.trajectory import MODES, Trajectory, validate_trajectory
from gsdit.errors import InputError
from gsdit.io.atomic import atomic_path

__all__ = ["FORMATS", "ORIGINAL_SIZE", "META_PREFIX", "intrinsics_for_size"]

ORIGINAL_SIZE = (1280, 720)
"""(W, H) the normalised intrinsics of a RealEstate10K file refer to (CameraCtrl's defaults)."""
META_PREFIX = "https://gsdit.invalid/trajectory?"
"""Line 1 of a file gsdit wrote: its query holds name, mode, size, fps and retimed."""
NUMBERS = 19


def _floats(tokens: list[str]) -> list[float] | None:
    try:
        return [float(t) for t in tokens]
    except ValueError:
        return None


def _detect(path: Path, head: str) -> bool:
    if path.suffix.lower() != ".txt":
        return False
    lines = [ln for ln in head.splitlines() if ln.strip()]
    if len(lines) < 2 or lines[0].startswith((" ", "\t")):
        return False
    first = lines[0].split()
    if len(first) != 1 or _floats(first) is not None:  # a URL, not numbers (traj.txt files are numbers)
        return False
    second = lines[1].split()
    return len(second) == NUMBERS and _floats(second) is not None


def _meta(line: str, where: str) -> dict:
    """The gsdit metadata of line 1 (empty for a real RealEstate10K URL)."""
    if not line.startswith(META_PREFIX):
        return {}
    try:
        query = urllib.parse.parse_qs(line[len(META_PREFIX) :].strip(), strict_parsing=True)
    except ValueError:
        raise InputError(f"{where}: cannot parse the gsdit query {line.strip()!r}") from None
    meta: dict = {k: v[-1] for k, v in query.items()}
    if meta.get("mode", "global") not in MODES:
        raise InputError(f"{where}: mode must be 'relative' or 'global', got {meta['mode']!r}")
    if "size" in meta:
        w, _, h = meta["size"].partition("x")
        if not (w.isdigit() and h.isdigit() and int(w) > 0 and int(h) > 0):
            raise InputError(f"{where}: size must be WxH in whole pixels, got {meta['size']!r}")
        meta["size"] = (int(w), int(h))
    if "fps" in meta:
        try:
            fps = float(meta["fps"])
        except ValueError:
            fps = math.nan
        if not (math.isfinite(fps) and fps > 0):
            raise InputError(f"{where}: fps must be a positive number, got {meta['fps']!r}")
        meta["fps"] = fps
    if meta.get("retimed", "0") not in ("0", "1"):
        raise InputError(f"{where}: retimed must be 0 or 1, got {meta['retimed']!r}")
    if meta.get("retimed") == "1" and "fps" not in meta:
        raise InputError(f"{where}: retimed=1 needs the fps the timestamps were written with")
    return meta


def intrinsics_for_size(
    norm: np.ndarray,  # [T, 4] fx, fy, cx, cy divided by the original W, H
    original: tuple[int, int],
    size: tuple[int, int],
) -> np.ndarray:  # [T, 3, 3] pixels of ``size``
    """CameraCtrl's rule: scale by the clip size; for another aspect ratio, rescale fx (clip narrower than
    the original) or fy (clip wider) so that pixels stay square."""
    (W0, H0), (W, H) = original, size
    fx, fy, cx, cy = (norm[:, i].copy() for i in range(4))
    if W0 * H == W * H0:
        fx, fy = fx * W, fy * H
    elif W0 / H0 > W / H:  # original wider: fit the height, crop the sides
        fx, fy = fx * H * (W0 / H0), fy * H
    else:  # original taller: fit the width, crop top and bottom
        fx, fy = fx * W, fy * W / (W0 / H0)
    K = np.zeros((norm.shape[0], 3, 3))
    K[:, 0, 0], K[:, 1, 1], K[:, 0, 2], K[:, 1, 2], K[:, 2, 2] = fx, fy, cx * W, cy * H, 1.0
    return K


def _read(path: Path, ctx: ImportContext) -> list[Trajectory]:
    lines = read_text(path).splitlines()
    if not lines or not lines[0].strip():
        raise InputError(f"{path}: line 1 must hold the video URL (RealEstate10K layout), got an empty line")
    meta = _meta(lines[0], f"{path}: line 1")
    stamps, norm, c2w = [], [], []
    for n, line in enumerate(lines[1:], start=2):
        tokens = line.split()
        if not tokens:
            continue
        where = f"{path}: line {n}"
        if len(tokens) != NUMBERS:
            raise InputError(
                f"{where}: expected {NUMBERS} numbers (timestamp, fx fy cx cy, 2 unused, 3x4 w2c), "
                f"got {len(tokens)}"
            )
        values = _floats(tokens)
        if values is None:
            bad = next(t for t in tokens if _floats([t]) is None)
            raise InputError(f"{where}: {bad!r} is not a number")
        v = np.array(values)
        if not np.all(np.isfinite(v)):
            raise InputError(f"{where}: non-finite value (NaN or inf)")
        if np.any(v[1:3] <= 0):
            raise InputError(f"{where}: focal lengths fx, fy must be positive, got {v[1]:g}, {v[2]:g}")
        w2c = np.eye(4)
        w2c[:3, :] = v[7:].reshape(3, 4)
        check_rigid(w2c, f"{where}: the world-to-camera matrix")
        stamps.append(v[0])
        norm.append(v[1:5])
        c2w.append(np.linalg.inv(w2c))
    if not c2w:
        raise InputError(f"{path}: no camera lines after the URL line")
    original = meta.get("size", ORIGINAL_SIZE)
    size = clip_size(ctx, original, str(path))
    K = intrinsics_for_size(np.array(norm), original, size)
    time = np.array(stamps) * meta["fps"] / 1e6 if meta.get("retimed") == "1" else None
    traj = Trajectory(np.stack(c2w), K, time, meta.get("mode", "global"), meta.get("name", path.stem))
    validate_trajectory(traj, where=str(path))
    return [traj]


def _write(traj: Trajectory, path: Path, ctx: ExportContext) -> None:
    W, H, K = export_setup(traj, ctx, path, "RealEstate10K")
    if not (math.isfinite(ctx.fps) and ctx.fps > 0):
        raise InputError(f"{path}: fps must be positive, got {ctx.fps}")
    query = {"name": traj.name, "mode": traj.mode, "size": f"{W}x{H}", "fps": repr(float(ctx.fps))}
    if traj.time is not None:
        query["retimed"] = "1"
    out = [META_PREFIX + urllib.parse.urlencode(query)]
    w2c = np.linalg.inv(traj.c2w)
    for t, s in enumerate(traj.source_times()):
        stamp = int(round(s * 1e6 / ctx.fps))
        k = (K[t, 0, 0] / W, K[t, 1, 1] / H, K[t, 0, 2] / W, K[t, 1, 2] / H)
        nums = [str(stamp), *(repr(float(x)) for x in k), "0", "0"]
        nums += [repr(float(x)) for x in w2c[t, :3, :].reshape(-1)]
        out.append(" ".join(nums))
    with atomic_path(path) as tmp:
        tmp.write_text("\n".join(out) + "\n")


FORMATS = [
    CameraFormat(
        name="realestate10k",
        description="RealEstate10K / CameraCtrl pose .txt (URL line, then timestamp, normalised K, 3x4 w2c)",
        suffixes=(".txt",),
        detect=_detect,
        read=_read,
        write=_write,
    )
]
