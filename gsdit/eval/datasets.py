"""Readers for the official TAP-Vid pickles and TAPVid-3D npz files, as the official evaluation reads them.

TAP-Vid (``tapnet/tapvid/evaluation_datasets.py``):

- DAVIS and RoboTAP pickles hold a dict ``{video_name: {"video", "points", "occluded"}}``, RGB-Stacking a
  list of such dicts, the generated Kinetics pickles either. ``video`` is [T, H, W, 3] uint8, or (Kinetics)
  a sequence of JPEG-encoded frames; ``points`` [n, T, 2] are (x, y) normalised so that multiplying by
  (W, H) gives raster pixels with pixel centres at integers (the Kinetics generator stores
  ``(x·W − 0.5) / W`` for an annotation x in [0, 1] of the image width); ``occluded`` is [n, T] bool.
- The official readers resize the frames to 256×256 (Lanczos, as ``mediapy.resize_video``), scale them to
  [−1, 1] and multiply the points by the *output* size: ``target_points = points · (256, 256)``. The
  metrics are computed in these raster coordinates.
- Queries: ``"first"`` takes each track's first visible point (tracks never visible are dropped);
  ``"strided"`` takes every visible point at frames 0, s, 2s, … (s = 5) as its own query, duplicating the
  track. A query is (t, y, x).

Each yielded sample is a dict with the official keys — ``video`` [1, T, 256, 256, 3] float32 in [−1, 1],
``query_points`` [1, Q, 3] (t, y, x), ``target_points`` [1, Q, T, 2] (x, y), ``occluded`` [1, Q, T], and
``trackgroup`` [1, Q] (the source track of each query) — plus gsdit extras: ``name``, ``frames``
[T, H, W, 3] uint8, ``source_hw`` (the stored frame size), ``query_t`` [Q] int, and ``query_xy`` [Q, 2]
and ``target_xy`` [Q, T, 2] in gsdit's continuous pixels of the output frames (raster + 0.5; see
:func:`gsdit.eval.tapvid.raster_to_continuous`). Because the official rescaling multiplies integer-centred
coordinates, a point's continuous position at 256 px differs from the rescaled full-resolution one by
0.5·(1 − 256/W) px; the metrics follow the official raster coordinates.

TAPVid-3D (``tapnet/tapvid3d/evaluation/evaluate_model.py``): npz files with ``images_jpeg_bytes`` [T],
``tracks_XYZ`` [T, n, 3] metres in the camera frame, ``visibility`` [T, n], ``queries_xyt`` [n, 3]
(x, y pixels of the stored frames, t), ``fx_fy_cx_cy`` [4] and, for moving cameras, ``extrinsics_w2c``
[T, 4, 4]. The official evaluation keeps the 3D tracks and multiplies the intrinsics by
256 / min(H, W) (:func:`tapvid3d_eval_scale`), so that the pixel thresholds are 256-resolution pixels.

Pickle files can carry code: :func:`gsdit.eval.safe_pickle.load_tapvid_pickle` loads them with only the
NumPy and builtin names a TAP-Vid file holds, and refuses any other before it runs.
"""

from __future__ import annotations

import io
import logging
import zipfile
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from PIL import Image

from gsdit.errors import InputError
from gsdit.eval.safe_pickle import load_restricted, load_tapvid_pickle
from gsdit.eval.tapvid import QUERY_MODES, _as_bool, continuous_to_raster, raster_to_continuous
from gsdit.eval.tapvid3d import compute_tapvid3d_metrics

__all__ = [
    "EVAL_RESOLUTION",
    "decode_jpeg",
    "resize_video",
    "sample_queries_first",
    "sample_queries_strided",
    "iter_tapvid_pickle",
    "TapVid3DSample",
    "load_tapvid3d_npz",
    "tapvid3d_eval_scale",
    "continuous_to_raster",
    "raster_to_continuous",
]

logger = logging.getLogger(__name__)

EVAL_RESOLUTION: tuple[int, int] = (256, 256)
"""(H, W) of the official TAP-Vid evaluation frames; TAPVid-3D uses 256 for the short side."""


# --- frames -----------------------------------------------------------------------------------------------


def decode_jpeg(data: bytes) -> np.ndarray:  # [H, W, 3] uint8
    """One JPEG-encoded frame -> RGB uint8 (PIL, as the official Kinetics reader decodes)."""
    try:
        with Image.open(io.BytesIO(bytes(data))) as im:
            return np.asarray(im.convert("RGB"), dtype=np.uint8)
    except Exception as exc:  # PIL raises several types for corrupt data
        raise InputError(f"cannot decode a JPEG frame ({type(exc).__name__}: {exc})") from exc


def _is_encoded(video: Any) -> bool:
    if isinstance(video, np.ndarray):
        return video.dtype.kind in "SO" or video.ndim == 1
    return len(video) > 0 and isinstance(video[0], (bytes, bytearray, np.bytes_))


def _frames_uint8(video: Any, what: str) -> np.ndarray:  # [T, H, W, 3] uint8
    if _is_encoded(video):
        frames = np.stack([decode_jpeg(f) for f in video])
    else:
        frames = np.asarray(video)
    if frames.ndim != 4 or frames.shape[-1] != 3 or frames.dtype != np.uint8:
        raise InputError(
            f"{what}: video must be [T, H, W, 3] uint8 or JPEG frames, got {frames.dtype} {frames.shape}"
        )
    return frames


def resize_video(
    frames: np.ndarray,  # [T, H, W, 3] uint8
    hw: Sequence[int],
) -> np.ndarray:  # [T, h, w, 3] uint8
    """Resize every frame to (h, w) with PIL's Lanczos filter, as ``mediapy.resize_video`` does for uint8."""
    h, w = int(hw[0]), int(hw[1])
    if h <= 0 or w <= 0:
        raise InputError(f"resize size must be positive (H, W), got {tuple(hw)}")
    out = np.empty((frames.shape[0], h, w, 3), dtype=np.uint8)
    for t, frame in enumerate(frames):
        out[t] = np.asarray(Image.fromarray(frame).resize((w, h), resample=Image.Resampling.LANCZOS))
    return out


# --- TAP-Vid queries ----------------------------------------------------------------------------------------


def _check_tracks(target_occluded: Any, target_points: Any) -> tuple[np.ndarray, np.ndarray]:
    occ = _as_bool("occluded", target_occluded)
    pts = np.asarray(target_points, dtype=np.float64)
    if occ.ndim != 2 or pts.shape != occ.shape + (2,):
        raise InputError(f"points must be [n, T, 2] and occluded [n, T], got {pts.shape} and {occ.shape}")
    return occ, pts


def sample_queries_strided(
    target_occluded: np.ndarray,  # [n, T] bool
    target_points: np.ndarray,  # [n, T, 2] (x, y)
    frames: np.ndarray,  # [T, H, W, 3]
    query_stride: int = 5,
) -> dict[str, np.ndarray]:
    """Queries at frames 0, s, 2s, …: every track visible there becomes a query (t, y, x) of its own.

    Same output as the official ``sample_queries_strided``: ``video`` [1, T, H, W, 3], ``query_points``
    [1, Q, 3], ``target_points`` [1, Q, T, 2], ``occluded`` [1, Q, T], ``trackgroup`` [1, Q]; queries are
    ordered by frame, then by track.
    """
    occ, pts = _check_tracks(target_occluded, target_points)
    if int(query_stride) < 1:
        raise InputError(f"query_stride must be >= 1, got {query_stride}")
    n, T = occ.shape
    track_ids, times = [], []
    for t in range(0, T, int(query_stride)):
        seen = np.flatnonzero(~occ[:, t])
        track_ids.append(seen)
        times.append(np.full(seen.shape, t, dtype=np.int64))
    track = np.concatenate(track_ids) if track_ids else np.zeros(0, np.int64)
    t_q = np.concatenate(times) if times else np.zeros(0, np.int64)
    xy = pts[track, t_q]  # [Q, 2]
    query = np.stack([t_q.astype(np.float64), xy[:, 1], xy[:, 0]], axis=-1).reshape(-1, 3)
    return {
        "video": np.asarray(frames)[None],
        "query_points": query[None],
        "target_points": pts[track][None],
        "occluded": occ[track][None],
        "trackgroup": track[None],
    }


def sample_queries_first(
    target_occluded: np.ndarray,  # [n, T] bool
    target_points: np.ndarray,  # [n, T, 2] (x, y)
    frames: np.ndarray,  # [T, H, W, 3]
) -> dict[str, np.ndarray]:
    """One query per track at its first visible frame; tracks never visible are dropped.

    Same output as the official ``sample_queries_first`` (``video``, ``query_points`` [1, Q, 3] (t, y, x),
    ``target_points``, ``occluded``), plus ``trackgroup`` [1, Q], the index of each kept track.
    """
    occ, pts = _check_tracks(target_occluded, target_points)
    keep = np.flatnonzero(np.any(~occ, axis=1))
    first = np.argmax(~occ[keep], axis=1)  # index of the first visible frame
    xy = pts[keep, first]
    query = np.stack([first.astype(np.float64), xy[:, 1], xy[:, 0]], axis=-1).reshape(-1, 3)
    return {
        "video": np.asarray(frames)[None],
        "query_points": query[None],
        "target_points": pts[keep][None],
        "occluded": occ[keep][None],
        "trackgroup": keep[None],
    }


def iter_tapvid_pickle(
    path: str | Path,
    query_mode: str = "strided",
    resolution: Sequence[int] | None = EVAL_RESOLUTION,
    query_stride: int = 5,
) -> Iterator[dict[str, Any]]:
    """Samples of a TAP-Vid pickle (DAVIS, RGB-Stacking, RoboTAP, Kinetics), read as the official readers do.

    ``resolution`` (H, W) resizes the frames (None keeps the stored size); the raster coordinates are
    ``points · (W, H)`` of the output frames. See the module docstring for the keys. The file is read
    and its layout checked when this is called; each video is decoded as it is yielded.
    """
    if query_mode not in QUERY_MODES:
        raise InputError(f"query_mode must be one of {QUERY_MODES}, got {query_mode!r}")
    path = Path(path)
    data = load_tapvid_pickle(path)
    if isinstance(data, dict):
        items = [(str(k), v) for k, v in data.items()]
    elif isinstance(data, (list, tuple)):
        items = [(f"{path.stem}/{i}", v) for i, v in enumerate(data)]
    else:
        raise InputError(f"{path}: expected a dict or list of videos, got {type(data).__name__}")
    for name, example in items:
        if not isinstance(example, dict) or not {"video", "points", "occluded"} <= set(example):
            raise InputError(f"{path}: video {name!r} must be a dict with keys 'video', 'points', 'occluded'")
    return _tapvid_samples(path, items, query_mode, resolution, query_stride)


def _tapvid_samples(path, items, query_mode, resolution, query_stride) -> Iterator[dict[str, Any]]:
    for name, example in items:
        what = f"{path}: video {name!r}"
        frames = _frames_uint8(example["video"], what)
        source_hw = (int(frames.shape[1]), int(frames.shape[2]))
        if resolution is not None and tuple(resolution) != source_hw:
            frames = resize_video(frames, resolution)
        h, w = int(frames.shape[1]), int(frames.shape[2])
        occ, pts = _check_tracks(example["occluded"], example["points"])
        if occ.shape[1] != frames.shape[0]:
            raise InputError(f"{what}: {occ.shape[1]} annotated frames but {frames.shape[0]} video frames")
        raster = pts * np.array([w, h], dtype=np.float64)  # official: points * [W, H] of the output frames
        video = frames.astype(np.float32) / 255.0 * 2.0 - 1.0
        if query_mode == "strided":
            sample = sample_queries_strided(occ, raster, video, query_stride)
        else:
            sample = sample_queries_first(occ, raster, video)
        q = sample["query_points"][0]
        sample.update(
            name=name,
            frames=frames,
            source_hw=source_hw,
            query_t=np.round(q[:, 0]).astype(np.int64),
            query_xy=raster_to_continuous(q[:, [2, 1]]),
            target_xy=raster_to_continuous(sample["target_points"][0]),
        )
        yield sample


# --- TAPVid-3D ----------------------------------------------------------------------------------------------


def tapvid3d_eval_scale(height: int, width: int, smallest_side: int = 256) -> tuple[tuple[int, int], float]:
    """The official evaluation resolution: ((h, w) with the short side ``smallest_side``, scale factor).

    The intrinsics used by the metric thresholds are the stored ones times the factor.
    """
    if height <= 0 or width <= 0:
        raise InputError(f"image size must be positive, got {(height, width)}")
    factor = smallest_side / min(height, width)
    hw = np.round(np.array([height, width]) * factor)
    return (int(hw[0]), int(hw[1])), float(factor)


@dataclass
class TapVid3DSample:
    """One TAPVid-3D video with its ground truth, as stored (t-major axes, as the official files)."""

    name: str
    tracks_xyz: np.ndarray  # [T, n, 3] float metres, camera frame (OpenCV axes)
    visibility: np.ndarray  # [T, n] bool
    queries_xyt: np.ndarray  # [n, 3] (x, y, t), x, y in stored-frame pixels
    intrinsics: np.ndarray  # [4] (fx, fy, cx, cy) of the stored frames
    image_hw: tuple[int, int]  # stored frame size (H, W)
    frames: np.ndarray | None = None  # [T, H, W, 3] uint8 (None when not decoded)
    extrinsics_w2c: np.ndarray | None = None  # [T, 4, 4] world-to-camera, moving-camera sources only
    extra: dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def query_points(self) -> np.ndarray:  # [n, 3] (t, y, x), what the official evaluation passes
        return self.queries_xyt[..., ::-1]

    @property
    def eval_intrinsics(self) -> np.ndarray:  # [4] intrinsics scaled to the 256-short-side resolution
        _, factor = tapvid3d_eval_scale(*self.image_hw)
        return self.intrinsics * factor

    def K(self) -> np.ndarray:  # [3, 3] of the stored frames
        fx, fy, cx, cy = (float(v) for v in self.intrinsics)
        return np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])

    def metrics(
        self,
        pred_tracks_xyz: np.ndarray,  # [T, n, 3]
        pred_visibility: np.ndarray,  # [T, n] bool
        scaling: str = "median",
        **kwargs: Any,
    ) -> dict[str, np.ndarray]:
        """The official per-video evaluation call of ``evaluate_model.py`` on this sample."""
        pred_vis = _as_bool("pred_visibility", pred_visibility)
        return compute_tapvid3d_metrics(
            gt_occluded=~self.visibility,
            gt_tracks=self.tracks_xyz,
            pred_occluded=~pred_vis,
            pred_tracks=pred_tracks_xyz,
            intrinsics_params=self.eval_intrinsics,
            scaling=scaling,
            query_points=self.query_points,
            order="t n",
            **kwargs,
        )


_TAPVID3D_KEYS = {  # official key -> README spelling accepted as a fallback
    "tracks_XYZ": "tracks_xyz",
    "visibility": "visibility",
    "queries_xyt": "queries_xyt",
    "fx_fy_cx_cy": "intrinsics",
    "images_jpeg_bytes": "images_jpeg_bytes",
}


def _npz_member(npz: Any, path: Path, name: str, allow_pickle: bool) -> np.ndarray:
    """``npz[name]``; an object array (pickled inside the npz) only with ``allow_pickle``, and then read
    with the restricted unpickler of :mod:`gsdit.eval.safe_pickle` (never NumPy's plain ``pickle.load``)."""
    try:
        return npz[name]
    except ValueError as exc:  # an object array, refused by allow_pickle=False
        if not allow_pickle:
            raise InputError(f"{path}: key {name!r} needs allow_pickle=True ({exc})") from exc
    what = f"{path} (key {name!r})"
    try:
        with zipfile.ZipFile(path) as zf, zf.open(f"{name}.npy") as f:
            version = np.lib.format.read_magic(f)
            if version not in ((1, 0), (2, 0)):
                raise InputError(f"{what}: .npy format version {version} is not supported for object arrays")
            read = (
                np.lib.format.read_array_header_1_0
                if version == (1, 0)
                else np.lib.format.read_array_header_2_0
            )
            shape, _, dtype = read(f)
            arr = load_restricted(f, what)
    except (OSError, ValueError, KeyError, zipfile.BadZipFile) as exc:
        raise InputError(f"cannot read {what} ({type(exc).__name__}: {exc})") from exc
    if not isinstance(arr, np.ndarray) or arr.shape != tuple(shape) or arr.dtype != dtype:
        raise InputError(f"{what}: the pickled array does not match its header {dtype} {tuple(shape)}")
    return arr


def load_tapvid3d_npz(
    path: str | Path, decode_frames: bool = True, allow_pickle: bool = False
) -> TapVid3DSample:
    """Read one TAPVid-3D npz (keys as the official loader reads them; see the module docstring).

    ``decode_frames=False`` skips JPEG decoding (only the first frame is decoded, for the image size).
    Files whose JPEG frames are stored as an object array need ``allow_pickle=True``; such arrays are read
    with the restricted unpickler (plain arrays, bytes and numbers only: nothing in the file is run).
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"TAPVid-3D file not found: {path}")
    try:
        npz = np.load(path, allow_pickle=False)  # object arrays: _npz_member's restricted unpickler
    except Exception as exc:
        raise InputError(f"cannot read TAPVid-3D npz {path} ({type(exc).__name__}: {exc})") from exc
    with npz:
        got: dict[str, np.ndarray] = {}
        for key, alias in _TAPVID3D_KEYS.items():
            name = key if key in npz.files else alias
            if name not in npz.files:
                raise InputError(f"{path}: missing key {key!r} (has {sorted(npz.files)})")
            got[key] = _npz_member(npz, path, name, allow_pickle)
        w2c = (
            _npz_member(npz, path, "extrinsics_w2c", allow_pickle) if "extrinsics_w2c" in npz.files else None
        )
        extra = {
            k: _npz_member(npz, path, k, allow_pickle)
            for k in npz.files
            if k not in _TAPVID3D_KEYS and k not in _TAPVID3D_KEYS.values() and k != "extrinsics_w2c"
        }

    tracks = np.asarray(got["tracks_XYZ"], dtype=np.float64)
    vis = _as_bool("visibility", got["visibility"])
    queries = np.asarray(got["queries_xyt"], dtype=np.float64)
    intr = np.asarray(got["fx_fy_cx_cy"], dtype=np.float64).reshape(-1)
    jpegs = got["images_jpeg_bytes"]
    if tracks.ndim != 3 or tracks.shape[-1] != 3 or vis.shape != tracks.shape[:2]:
        raise InputError(
            f"{path}: tracks_XYZ must be [T, n, 3] and visibility [T, n], got {tracks.shape}, {vis.shape}"
        )
    T, n = vis.shape
    if queries.shape != (n, 3) or intr.shape != (4,) or len(jpegs) != T:
        raise InputError(
            f"{path}: expected queries_xyt [{n}, 3], fx_fy_cx_cy [4] and {T} JPEG frames, "
            f"got {queries.shape}, {intr.shape}, {len(jpegs)}"
        )
    if decode_frames:
        frames = np.stack([decode_jpeg(b) for b in jpegs])
        hw = (int(frames.shape[1]), int(frames.shape[2]))
    else:
        frames = None
        first = decode_jpeg(jpegs[0])
        hw = (int(first.shape[0]), int(first.shape[1]))
    return TapVid3DSample(
        name=path.stem,
        tracks_xyz=tracks,
        visibility=vis,
        queries_xyt=queries,
        intrinsics=intr,
        image_hw=hw,
        frames=frames,
        extrinsics_w2c=None if w2c is None else np.asarray(w2c, dtype=np.float64),
        extra=extra,
    )
