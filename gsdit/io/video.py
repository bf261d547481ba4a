"""Video files and frame folders in, H.264 mp4 out, and :func:`load_clip` with the paper's preprocessing.

Reading: ``.mp4 .mov .m4v .webm .mkv .avi`` are decoded with PyAV (FFmpeg) to RGB; a folder of
``.jpg/.jpeg/.png`` frames is read in natural order (see :mod:`gsdit.io.frames`). A folder carries no frame
rate, so it takes the ``fps`` argument, 24 by default (DAVIS is captured at 24 fps). Taking every
``stride``-th frame divides the frame rate: the clip's ``fps`` is ``source_fps / stride``.

Writing: H.264 (libx264, yuv420p, constant quality ``crf``) in mp4. yuv420p needs even sizes, so an odd
height or width gets one extra row/column that repeats the last one (edge replication; the file is then one
pixel taller/wider than the frames).

A damaged file is an error naming it, never a shorter clip: decoding errors, and a stream that ends more
than 5 % (at least 2 frames) before the frame count its container declares (or its duration × rate) — a
download cut short, whose index at the front (mp4 "faststart") still lists every frame. Reading only the
first frames (``max_frames``) of such a file stops before the damage and works.
"""

from __future__ import annotations

import logging
import os
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path

import numpy as np

from gsdit.errors import InputError
from gsdit.io.atomic import atomic_path
from gsdit.io.clip import Clip
from gsdit.io.frames import (
    check_selection,
    frame_numbers,
    list_frames,
    read_frame_folder,
    read_masks,
    to_uint8,
)
from gsdit.io.intrinsics import K_from_fov, default_K, load_K
from gsdit.io.preprocess import Geometry, preprocess_geometry

__all__ = [
    "VIDEO_EXTENSIONS",
    "DEFAULT_FOLDER_FPS",
    "DecodedVideo",
    "decode_video",
    "read_video",
    "write_video",
    "load_clip",
]

log = logging.getLogger(__name__)

VIDEO_EXTENSIONS = (".mp4", ".mov", ".m4v", ".webm", ".mkv", ".avi")
DEFAULT_FOLDER_FPS = 24.0  # frame folders carry no rate; DAVIS sequences are 24 fps
FRAME_COUNT_TOLERANCE = 0.05  # decoded frames may fall short of the declared count by this (or 2)


@dataclass
class DecodedVideo:
    """Decoded frames with where they came from."""

    frames: np.ndarray  # [T, H, W, 3] uint8 RGB
    fps: float  # effective rate of the selected frames: source_fps / stride
    indices: list[int]  # source frame index (position) of each frame
    source_fps: float
    numbers: list[int] | None = None  # source frame number of each frame (io.frames): None = the indices
    first_number: int = 0  # the source's first frame number


def _check_fps(fps: float | None) -> float | None:
    if fps is None:
        return None
    try:
        fps = float(fps)
    except (TypeError, ValueError):
        raise InputError(f"fps must be a number, got {fps!r}") from None
    if not np.isfinite(fps) or fps <= 0:
        raise InputError(f"fps must be positive, got {fps}")
    return fps


def _interp():
    from av.video.reformatter import Interpolation

    return Interpolation.BICUBIC | Interpolation.ACCURATE_RND


def _frame_to_rgb(frame) -> np.ndarray:
    """RGB uint8 [H, W, 3] of a decoded frame.

    Subsampled YUV (4:2:0, 4:2:2) is first upsampled to 4:4:4 with bicubic chroma and accurate rounding:
    swscale's direct yuv420p → rgb24 path is biased by about −1 grey level and doubles the round-trip error.
    """
    name = frame.format.name
    kw = {}
    if frame.color_range:
        kw["src_color_range"] = frame.color_range
    if name.startswith(("yuv420p", "yuvj420p", "yuv422p", "yuvj422p")):
        try:
            frame = frame.reformat(
                format=name.replace("420", "444").replace("422", "444"), interpolation=_interp()
            )
        except (ValueError, TypeError):
            pass  # no 4:4:4 twin of this format: convert directly
    return frame.to_ndarray(format="rgb24", **kw)


def _declared_frames(container, stream, fps: float) -> int | None:
    """How many frames the container says the stream has: its frame count, else duration × rate."""
    if stream.frames:
        return int(stream.frames)
    seconds = None
    if stream.duration and stream.time_base:
        seconds = float(stream.duration * stream.time_base)
    elif container.duration:
        seconds = container.duration / 1_000_000  # av.time_base
    if seconds is None or fps <= 0:
        return None
    return int(seconds * fps)


def _decode_file(
    path: Path, start: int, stride: int, max_frames: int | None
) -> tuple[list[np.ndarray], list[int], float, int]:
    """Decoded selected frames, their indices, the stream's frame rate and the number of frames decoded."""
    import av

    frames, indices, n = [], [], 0
    try:
        with av.open(str(path)) as container:
            if not container.streams.video:
                raise InputError(f"{path.name} has no video stream")
            stream = container.streams.video[0]
            stream.thread_type = "AUTO"
            rate = stream.average_rate or stream.guessed_rate or stream.base_rate
            fps = float(rate) if rate else 0.0
            declared = _declared_frames(container, stream, fps)
            for i, frame in enumerate(container.decode(stream)):
                n = i + 1
                if i >= start and (i - start) % stride == 0:
                    img = _frame_to_rgb(frame)
                    rot = int(getattr(frame, "rotation", 0) or 0)
                    if rot % 90 == 0 and rot % 360 != 0:
                        # the display matrix rotates the frame counter-clockwise by `rot` degrees
                        img = np.ascontiguousarray(np.rot90(img, k=rot // 90))
                    frames.append(img)
                    indices.append(i)
                    if max_frames is not None and len(frames) >= max_frames:
                        break
            else:  # decoded to the end: as many frames as the container declares?
                if declared is not None and declared - n > max(2, round(FRAME_COUNT_TOLERANCE * declared)):
                    raise InputError(
                        f"video {path} is cut short or damaged: it declares {declared} frames, "
                        f"only {n} decode"
                    )
    except InputError:
        raise
    except (av.FFmpegError, OSError, ValueError, IndexError) as e:
        msg = getattr(e, "strerror", None) or (str(e).splitlines()[0] if str(e) else type(e).__name__)
        raise InputError(f"cannot decode video {path.name}: {msg}") from None
    return frames, indices, fps, n


def decode_video(
    path: str | os.PathLike,
    max_frames: int | None = None,
    stride: int = 1,
    start: int = 0,
    *,
    fps: float | None = None,
    pattern: str | None = None,
) -> DecodedVideo:
    """Decode a video file or frame folder, keeping source frames ``start, start+stride, ...``.

    ``fps`` overrides the source frame rate (a folder's rate defaults to :data:`DEFAULT_FOLDER_FPS`).
    ``pattern`` is a glob that selects the frame files of a folder (e.g. ``"*.color.jpg"``).
    """
    path = Path(path)
    check_selection(start, stride, max_frames)
    fps = _check_fps(fps)
    if not path.exists():
        raise InputError(f"video {path} does not exist")
    if path.is_dir():
        frames, indices = read_frame_folder(
            path, start=start, stride=stride, max_frames=max_frames, pattern=pattern
        )
        src_fps = fps if fps is not None else DEFAULT_FOLDER_FPS
        nums = frame_numbers(list_frames(path, pattern))
        if nums is None:
            return DecodedVideo(frames, src_fps / stride, indices, src_fps)
        return DecodedVideo(frames, src_fps / stride, indices, src_fps, [nums[i] for i in indices], min(nums))
    if path.suffix.lower() not in VIDEO_EXTENSIONS:
        raise InputError(
            f"unsupported video file {path.name} "
            f"(expected {', '.join(VIDEO_EXTENSIONS)} or a folder of frames)"
        )
    frames, indices, src_fps, n = _decode_file(path, int(start), int(stride), max_frames)
    if not frames:
        if n > 0:
            raise InputError(f"start={start} is past the last frame (video {path.name} has {n} frames)")
        raise InputError(f"video {path.name} has no frames")
    if fps is not None:
        src_fps = fps
    elif src_fps <= 0:
        log.warning("video %s has no frame rate; assuming %g fps", path.name, DEFAULT_FOLDER_FPS)
        src_fps = DEFAULT_FOLDER_FPS
    shapes = {f.shape for f in frames}
    if len(shapes) > 1:
        raise InputError(f"video {path.name} changes frame size mid-stream ({sorted(shapes)})")
    return DecodedVideo(np.stack(frames), src_fps / stride, indices, src_fps)


def read_video(
    path: str | os.PathLike,
    max_frames: int | None = None,
    stride: int = 1,
    start: int = 0,
    *,
    fps: float | None = None,
    pattern: str | None = None,
) -> tuple[np.ndarray, float]:
    """Frames [T, H, W, 3] uint8 RGB and effective fps (source fps / stride) of a video or frame folder."""
    v = decode_video(path, max_frames, stride, start, fps=fps, pattern=pattern)
    return v.frames, v.fps


def write_video(
    path: str | os.PathLike, frames: np.ndarray, fps: float, crf: int = 18, deterministic: bool = False
) -> Path:
    """Write an H.264 mp4 (libx264, yuv420p) atomically.

    ``frames``: [T, H, W, 3] uint8 or float in [0, 1]; or [T, H, W] grey (e.g. bool masks → 0/255), written
    as grey video (the channel replicated). Odd sizes are padded to even by repeating the last row/column.

    ``deterministic=True``: the same frames give the same bytes on every run. x264's default SIMD code did
    not on an AVX-512 machine (4 different files from 10 encodes of one 17-frame clip, decoded frames up
    to 13 levels apart; without AVX-512 or in C, 1); this encodes with x264's C code (``asm=0``), about 3×
    slower (1.1 s for 49 frames of 320×512 on one core).
    """
    import av

    path = Path(path)
    fps = _check_fps(fps)
    if fps is None:
        raise InputError("fps is required to write a video")
    if not (0 <= int(crf) <= 51):
        raise InputError(f"crf must be in 0..51, got {crf}")
    frames = to_uint8(frames)
    if frames.ndim == 3:
        frames = np.repeat(frames[..., None], 3, axis=-1)
    if frames.ndim != 4 or frames.shape[-1] != 3 or frames.shape[0] == 0:
        raise InputError(f"frames must be [T,H,W,3] or [T,H,W] with T > 0, got {tuple(frames.shape)}")
    T, H, W = frames.shape[:3]
    ph, pw = H % 2, W % 2
    if ph or pw:
        log.info("padding %dx%d frames to %dx%d for yuv420p (edge replication)", W, H, W + pw, H + ph)
        frames = np.pad(frames, ((0, 0), (0, ph), (0, pw), (0, 0)), mode="edge")
    rate = Fraction(fps).limit_denominator(1001)
    with atomic_path(path) as tmp:
        with av.open(str(tmp), mode="w", format="mp4") as container:
            stream = container.add_stream("libx264", rate=rate)
            stream.width, stream.height = W + pw, H + ph
            stream.pix_fmt = "yuv420p"
            stream.options = {"crf": str(int(crf))} | ({"x264-params": "asm=0"} if deterministic else {})
            for f in frames:
                yuv = av.VideoFrame.from_ndarray(f, format="rgb24").reformat(
                    format="yuv420p", interpolation=_interp()
                )
                for packet in stream.encode(yuv):
                    container.mux(packet)
            for packet in stream.encode():
                container.mux(packet)
    log.debug("wrote %d frames (%dx%d, %g fps) to %s", T, W + pw, H + ph, fps, path)
    return path


def _source_K(
    K: np.ndarray | str | os.PathLike | None, fov: float | None, width: int, height: int
) -> tuple[np.ndarray, str]:
    """Intrinsics of the source frames (before preprocessing) and where they came from."""
    if K is not None and fov is not None:
        raise InputError("give either K or fov, not both")
    if K is not None:
        if isinstance(K, str | os.PathLike):
            return np.asarray(load_K(K, width=width, height=height), dtype=np.float64), str(K)
        K = np.asarray(K, dtype=np.float64)
        if K.shape != (3, 3) or not np.all(np.isfinite(K)):
            raise InputError(f"K must be a finite 3x3 matrix, got shape {K.shape}")
        return K, "given"
    if fov is not None:
        return np.asarray(K_from_fov(width, height, float(fov)), dtype=np.float64), f"fov {fov}"
    return np.asarray(default_K(width, height), dtype=np.float64), "default"


def _clip_name(path: Path) -> str:
    """``camel`` for ``camel.mp4`` and for ``davis/camel/frames`` (generic frame-folder names are skipped)."""
    if path.is_file():
        return path.stem
    path = path.resolve()
    if path.name.lower() in ("frames", "images", "rgb", "color", "jpegimages", "imgs") and path.parent.name:
        return path.parent.name
    return path.name


def load_clip(
    path: str | os.PathLike,
    *,
    max_frames: int | None = None,
    stride: int = 1,
    start: int = 0,
    size: tuple[int, int] | str | None = None,
    resize_mode: str = "crop",
    fps: float | None = None,
    K: np.ndarray | str | os.PathLike | None = None,
    fov: float | None = None,
    masks: str | os.PathLike | None = None,
    pattern: str | None = None,
    mask_pattern: str | None = None,
    name: str | None = None,
) -> Clip:
    """Load a video or frame folder as a :class:`~gsdit.io.clip.Clip`, preprocessed as in the paper.

    1. Take source frames ``start, start+stride, ...`` (at most ``max_frames``).
    2. Bring them to ``size`` (H, W), e.g. ``(320, 512)``: ``resize_mode="crop"`` resizes so the frames cover
       the size with their aspect ratio kept, then centre-crops; ``"resize"`` stretches; ``"pad"`` fits and
       pads (see :mod:`gsdit.io.preprocess`). ``size=None`` keeps the source size.
    3. Intrinsics: ``K`` (a 3×3 array or a file, of the *source* frames), else from a horizontal ``fov`` in
       degrees, else the default 60° horizontal field of view; transformed with the frames.
    4. Optional ``masks``: a folder of mask images, taken with the same frames and the same geometry.

    ``clip.meta`` records ``frame_indices`` (source positions), ``frame_numbers`` and ``first_frame_number``
    (the source's frame numbers, for matching depth and mask folders by number: :mod:`gsdit.io.frames`),
    ``source_size`` (H, W), ``source_fps`` and ``geometry`` so
    that depth files can later be registered with the clip (:func:`gsdit.depth.load_depth`).
    """
    path = Path(path)
    v = decode_video(path, max_frames, stride, start, fps=fps, pattern=pattern)
    H0, W0 = v.frames.shape[1:3]
    geo: Geometry = preprocess_geometry((H0, W0), size, resize_mode)
    K0, k_source = _source_K(K, fov, W0, H0)
    numbers = list(v.numbers) if v.numbers is not None else list(v.indices)
    clip_masks = None
    if masks is not None:
        clip_masks = read_masks(
            masks,
            indices=v.indices,
            numbers=numbers,
            first_number=v.first_number,
            geometry=geo,
            pattern=mask_pattern,
        )
    frames = geo.apply_frames(v.frames)
    log.debug(
        "loaded %s: %d frames %dx%d -> %dx%d (%s), %.3g fps",
        path.name,
        len(v.indices),
        W0,
        H0,
        geo.out_hw[1],
        geo.out_hw[0],
        geo.mode,
        v.fps,
    )
    meta = {
        "source": str(path),
        "frame_indices": list(v.indices),
        "frame_numbers": numbers,
        "first_frame_number": int(v.first_number),
        "stride": int(stride),
        "source_size": (int(H0), int(W0)),
        "source_fps": float(v.source_fps),
        "geometry": geo.to_dict(),
        "K_source": k_source,
    }
    return Clip(
        frames=frames,
        fps=float(v.fps),
        K=geo.apply_K(K0),
        masks=clip_masks,
        name=name or _clip_name(path),
        meta=meta,
    )
