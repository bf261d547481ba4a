"""A Kubric-MOVi-like training set of synthetic RGB-D sequences with exact dense tracks.

D3D-PT is trained on 11,000 24-frame RGB-D sequences at 512×512 (GS-DiT, Sec. 4); ``gsdit synth dataset``
writes the same kind of data from our procedural scenes: RGB, metric depth, intrinsics, camera poses,
object ids, and the exact dense tracks (2D position, camera depth, visibility) of every pixel of one
random query frame (:func:`gsdit.synth.groundtruth.dense_tracks`).

Seeds (:mod:`gsdit.core.seeds`): sequence i uses scene seed ``base_seed + i``; training sets start at
``TRAIN_BASE_SEED`` = 1,000,000 and may never reach the held-out seeds 0..999. Everything about a sequence
— the scene (:func:`sequence_scene`: object count and field of view drawn from the seed, then
:func:`gsdit.synth.make_scene`) and its query frame — follows from its seed, so the same command rebuilds
the same files.

The project's training set is rebuilt, deterministically, by (≈4 MB per sequence; resumable — run the
same command again after an interruption)::

    gsdit synth dataset --out data/gsdit-synth-train --num 1000 --frames 24 --size 256

(base seed 1,000,000, two worker processes; ``--num 2000`` extends it with sequences 1000..1999.)
Arrays are identical between runs and machines with the same numpy/numba; only the zip metadata of the
npz files differs.

Layout of a dataset folder::

    DIR/dataset.json                       parameters (format, version, frames, height, width, base_seed,
                                           shard_size, encoding); a resumed run must match them
    DIR/shard-0000/seq-000000.npz          sequence i in shard i // shard_size
    DIR/shard-0000/seq-000001.npz ...

Each ``seq-NNNNNN.npz`` (``numpy.savez_compressed``, written atomically: a file exists whole or not at
all, so an interrupted run resumes by skipping the files present) holds, for T frames of H×W:

=================  ===================  =============================================================
key                dtype, shape         meaning / encoding
=================  ===================  =============================================================
``rgb``            uint8 [T,H,W,3]      frames
``depth``          int16 [T,H,W]        metric z as float16 bit patterns, delta-coded along x (below)
``ids``            int8 [T,H,W]         object id per pixel (0 ground, 1 room, 2.. objects)
``K``              float64 [3,3]        intrinsics (continuous pixel convention)
``c2w``            float64 [T,4,4]      camera-to-world poses (OpenCV axes)
``times``          float64 [T]          scene time of each frame
``query_frame``    int64 []             the tracks' query frame q
``track_offset``   int16 [T,H,W,2]      round(32·(xy_t − pixel centre)), i.e. 1/32-px steps (max error
                                        1/64 px), clipped to ±32767 (±1024 px: such points are far out
                                        of frame, never visible), delta-coded along x
``track_depth``    int16 [T,H,W]        camera-t z of each query pixel, float16 bits, delta-coded
``track_visible``  uint8 [T,H,⌈W/8⌉]    visibility, ``numpy.packbits(axis=-1)``
``seed``           int64 []             scene seed
``scene``          uint8 [bytes]        the scene description (``Scene.to_dict``) as UTF-8 JSON
``format``         str                  "gsdit-synth-seq", ``version`` int64 (1)
=================  ===================  =============================================================

"Delta-coded along x" means ``numpy.diff(a, axis=W_axis, prepend=0)`` in wrapping int16 arithmetic,
undone exactly by ``numpy.cumsum(d, axis=W_axis, dtype=int16)``; it makes the smooth fields ~3× smaller
under zlib. float16 keeps depth to 4.9e-4 relative (2.4 mm at 5 m). A 24×256×256 sequence takes about
4.5 MB (≈2.9 MB of it RGB) instead of 12.6 MB for the float32 tracks alone. :func:`load_sequence` decodes.
"""

from __future__ import annotations

import json
import logging
import os
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gsdit.core.seeds import TRAIN_BASE_SEED, check_train_seeds
from gsdit.core.tracks import Tracks
from gsdit.errors import InputError
from gsdit.io.atomic import atomic_path
from gsdit.synth.generator import make_scene
from gsdit.synth.groundtruth import dense_tracks, pixel_centres
from gsdit.synth.raycast import render_scene
from gsdit.synth.scene import Scene

__all__ = [
    "DATASET_FORMAT",
    "SEQUENCE_FORMAT",
    "OFFSET_SCALE",
    "SynthSequence",
    "DatasetReport",
    "sequence_scene",
    "make_sequence",
    "encode_sequence",
    "load_sequence",
    "sequence_path",
    "list_sequences",
    "write_dataset",
]

logger = logging.getLogger(__name__)

DATASET_FORMAT = "gsdit-synth-dataset"
SEQUENCE_FORMAT = "gsdit-synth-seq"
VERSION = 1
OFFSET_SCALE = 32.0
"""Track offsets are stored in steps of 1/OFFSET_SCALE pixel."""
_INT16_MAX = 32767
_CONFIG_SALT = 0x5EED  # separates the config draws from make_scene's own stream of the same seed


@dataclass
class SynthSequence:
    """One decoded training sequence."""

    rgb: np.ndarray  # [T, H, W, 3] uint8
    depth: np.ndarray  # [T, H, W] float32 metres
    ids: np.ndarray  # [T, H, W] int8
    K: np.ndarray  # [3, 3]
    c2w: np.ndarray  # [T, 4, 4]
    times: np.ndarray  # [T]
    tracks: Tracks  # dense tracks of the query frame (xy, depth, visible, query_frame, K)
    seed: int
    scene: dict  # Scene.to_dict()


@dataclass
class DatasetReport:
    root: Path
    written: int  # sequences written by this run
    skipped: int  # sequences already present
    failed: list[tuple[int, str]]  # (index, error) of sequences that could not be made
    seconds: float
    bytes_total: int  # size of all sequence files in the folder

    @property
    def sequences_per_minute(self) -> float:
        return 60.0 * self.written / self.seconds if self.seconds > 0 else float("nan")


# ---------------------------------------------------------------------------------------------------------
# One sequence
# ---------------------------------------------------------------------------------------------------------


def sequence_scene(seed: int, frames: int = 24, height: int = 256, width: int = 256) -> tuple[Scene, int]:
    """The scene of training/evaluation seed ``seed`` and its query frame.

    From ``numpy.random.default_rng((0x5EED, seed))``: 3..8 foreground objects, a horizontal field of view
    in [50°, 70°] and a uniform query frame in 0..frames−1; then ``make_scene(seed, ...)``. If the objects
    cannot be placed, one fewer is tried (deterministically).
    """
    if int(seed) < 0:
        raise InputError(f"scene seed must be >= 0, got {seed}")
    rng = np.random.default_rng((_CONFIG_SALT, int(seed)))
    num_objects = int(rng.integers(3, 9))
    fov = float(rng.uniform(50.0, 70.0))
    query_frame = int(rng.integers(frames))
    last: InputError | None = None
    for n in range(num_objects, 0, -1):
        try:
            scene = make_scene(
                int(seed), num_frames=frames, height=height, width=width, num_objects=n, fov_deg=fov
            )
            return scene, query_frame
        except InputError as e:  # placement failed: try fewer objects
            last = e
    raise InputError(f"cannot build a scene for seed {seed}: {last}")


def _delta(a: np.ndarray, axis: int) -> np.ndarray:
    return np.diff(a, axis=axis, prepend=np.zeros_like(np.take(a, [0], axis=axis)))


def _undelta(d: np.ndarray, axis: int) -> np.ndarray:
    return np.cumsum(d, axis=axis, dtype=d.dtype)


def _f16_bits(a: np.ndarray) -> np.ndarray:  # float -> int16 float16 bit patterns (NaN -> 0)
    return (
        np.nan_to_num(np.asarray(a, np.float32), nan=0.0, posinf=0.0, neginf=0.0)
        .astype(np.float16)
        .view(np.int16)
    )


def make_sequence(seed: int, frames: int = 24, height: int = 256, width: int = 256) -> dict[str, np.ndarray]:
    """Render sequence ``seed`` and its exact dense tracks; returns the encoded arrays of ``seq-*.npz``."""
    scene, q = sequence_scene(seed, frames, height, width)
    render = render_scene(scene)
    tracks = dense_tracks(scene, q)
    return encode_sequence(
        render.rgb,
        render.depth,
        render.ids,
        render.K[0],
        render.c2w,
        render.times,
        tracks,
        seed,
        scene.to_dict(),
    )


def encode_sequence(
    rgb: np.ndarray,  # [T, H, W, 3] uint8
    depth: np.ndarray,  # [T, H, W]
    ids: np.ndarray,  # [T, H, W]
    K: np.ndarray,  # [3, 3]
    c2w: np.ndarray,  # [T, 4, 4]
    times: np.ndarray,  # [T]
    tracks: Tracks,
    seed: int,
    scene: dict,
) -> dict[str, np.ndarray]:
    """The compact arrays of one sequence (see the module docstring for the encoding)."""
    T, H, W = depth.shape
    grid = pixel_centres(H, W).reshape(H, W, 2)
    off = np.nan_to_num(tracks.xy.astype(np.float64) - grid, nan=0.0, posinf=0.0, neginf=0.0)
    off = np.clip(np.round(off * OFFSET_SCALE), -_INT16_MAX, _INT16_MAX).astype(np.int16)
    return {
        "format": np.array(SEQUENCE_FORMAT),
        "version": np.int64(VERSION),
        "rgb": np.ascontiguousarray(rgb, dtype=np.uint8),
        "depth": _delta(_f16_bits(depth), axis=2),
        "ids": np.asarray(ids).astype(np.int8),
        "K": np.asarray(K, np.float64),
        "c2w": np.asarray(c2w, np.float64),
        "times": np.asarray(times, np.float64),
        "query_frame": np.int64(tracks.query_frame),
        "track_offset": _delta(off, axis=2),
        "track_depth": _delta(_f16_bits(tracks.depth), axis=2),
        "track_visible": np.packbits(tracks.visible, axis=-1),
        "seed": np.int64(seed),
        "scene": np.frombuffer(json.dumps(scene).encode("utf-8"), dtype=np.uint8),
    }


def load_sequence(path: str | os.PathLike) -> SynthSequence:
    """Decode one ``seq-*.npz``; a wrong or unreadable file raises :class:`InputError`."""
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as z:
            if "format" not in z.files or str(z["format"]) != SEQUENCE_FORMAT:
                raise InputError(f"{path}: not a {SEQUENCE_FORMAT} file")
            if int(z["version"]) != VERSION:
                raise InputError(f"{path}: unsupported {SEQUENCE_FORMAT} version {int(z['version'])}")
            a = {k: z[k] for k in z.files}
    except FileNotFoundError:
        raise InputError(f"sequence file not found: {path}") from None
    except (OSError, ValueError, KeyError) as e:
        if isinstance(e, InputError):
            raise
        raise InputError(f"{path}: cannot read sequence ({e})") from None
    T, H, W = a["ids"].shape
    depth = _undelta(a["depth"], axis=2).view(np.float16).astype(np.float32)
    off = _undelta(a["track_offset"], axis=2).astype(np.float32) / OFFSET_SCALE
    xy = off + pixel_centres(H, W).reshape(H, W, 2).astype(np.float32)
    tdepth = _undelta(a["track_depth"], axis=2).view(np.float16).astype(np.float32)
    visible = np.unpackbits(a["track_visible"], axis=-1, count=W).astype(bool)
    K = a["K"]
    tracks = Tracks(xy=xy, depth=tdepth, visible=visible, query_frame=int(a["query_frame"]), K=K)
    return SynthSequence(
        rgb=a["rgb"],
        depth=depth,
        ids=a["ids"],
        K=K,
        c2w=a["c2w"],
        times=a["times"],
        tracks=tracks,
        seed=int(a["seed"]),
        scene=json.loads(a["scene"].tobytes().decode("utf-8")),
    )


# ---------------------------------------------------------------------------------------------------------
# The dataset folder
# ---------------------------------------------------------------------------------------------------------


def sequence_path(root: str | os.PathLike, index: int, shard_size: int = 100) -> Path:
    """``root/shard-SSSS/seq-NNNNNN.npz`` of sequence ``index``."""
    return Path(root) / f"shard-{index // shard_size:04d}" / f"seq-{index:06d}.npz"


def list_sequences(root: str | os.PathLike) -> list[Path]:
    """Every complete sequence file of a dataset folder, in index order."""
    root = Path(root)
    if not root.is_dir():
        raise InputError(f"dataset folder not found: {root}")
    return sorted(root.glob("shard-*/seq-*.npz"))


def _manifest(frames: int, height: int, width: int, base_seed: int, shard_size: int) -> dict:
    return {
        "format": DATASET_FORMAT,
        "version": VERSION,
        "frames": int(frames),
        "height": int(height),
        "width": int(width),
        "base_seed": int(base_seed),
        "shard_size": int(shard_size),
        "sequence_seed": "base_seed + index",
        "encoding": f"{SEQUENCE_FORMAT} v{VERSION} (see gsdit/synth/dataset.py)",
    }


def _check_manifest(root: Path, want: dict) -> None:
    path = root / "dataset.json"
    if path.exists():
        try:
            have = json.loads(path.read_text())
        except (OSError, ValueError) as e:
            raise InputError(f"{path}: unreadable ({e})") from None
        diff = {k: (have.get(k), v) for k, v in want.items() if have.get(k) != v}
        if diff:
            detail = ", ".join(f"{k}: folder has {a!r}, asked {b!r}" for k, (a, b) in diff.items())
            raise InputError(f"--out {root} holds a dataset with other parameters ({detail})")
    elif root.exists() and any(root.iterdir()):
        raise InputError(f"--out {root} exists, is not empty and is not a gsdit dataset (no dataset.json)")
    else:
        root.mkdir(parents=True, exist_ok=True)
        with atomic_path(path) as tmp:
            tmp.write_text(json.dumps(want, indent=2) + "\n")


def _worker_init() -> None:
    import numba

    numba.set_num_threads(1)  # one process per core; no oversubscription


def _write_one(path: str, seed: int, frames: int, height: int, width: int) -> int:
    arrays = make_sequence(seed, frames, height, width)
    with atomic_path(path) as tmp:
        np.savez_compressed(tmp, **arrays)
    return os.path.getsize(path)


def write_dataset(
    out: str | os.PathLike,
    num: int,
    frames: int = 24,
    height: int = 256,
    width: int = 256,
    base_seed: int = TRAIN_BASE_SEED,
    workers: int = 2,
    shard_size: int = 100,
    on_done: Callable[[int, int], None] | None = None,  # (sequences done, total to write this run)
) -> DatasetReport:
    """Write sequences 0..num−1 (scene seeds base_seed + i) to ``out``, skipping those already present.

    Resumable (complete files are skipped; partial ones never exist) and parallel over ``workers``
    processes (each with one numba thread). Running again with a larger ``num`` extends the set.
    """
    if num < 1:
        raise InputError(f"--num must be >= 1, got {num}")
    if frames < 2:
        raise InputError(f"--frames must be >= 2, got {frames}")
    if height < 16 or width < 16:
        raise InputError(f"--size must be at least 16x16, got {height}x{width}")
    if workers < 1:
        raise InputError(f"--workers must be >= 1, got {workers}")
    if shard_size < 1:
        raise InputError(f"shard_size must be >= 1, got {shard_size}")
    if base_seed < 0:
        raise InputError(f"--base-seed must be >= 0, got {base_seed}")
    check_train_seeds(base_seed, num)
    root = Path(out)
    _check_manifest(root, _manifest(frames, height, width, base_seed, shard_size))
    for stale in root.glob(
        "shard-*/.seq-*.partial.npz"
    ):  # left by an interrupted run (one writer per folder)
        stale.unlink(missing_ok=True)
    todo = [i for i in range(num) if not sequence_path(root, i, shard_size).exists()]
    skipped = num - len(todo)
    logger.info("synth dataset %s: %d to write, %d present", root, len(todo), skipped)
    failed: list[tuple[int, str]] = []
    t0 = time.perf_counter()
    done = 0

    def finish(i: int, err: BaseException | None) -> None:
        nonlocal done
        done += 1
        if err is not None:
            failed.append((i, f"{type(err).__name__}: {err}"))
            logger.warning("sequence %d (seed %d) failed: %s", i, base_seed + i, err)
        if on_done is not None:
            on_done(done, len(todo))

    args = [(str(sequence_path(root, i, shard_size)), base_seed + i, frames, height, width) for i in todo]
    if workers == 1 or len(todo) <= 1:
        for i, a in zip(todo, args, strict=True):
            try:
                _write_one(*a)
                finish(i, None)
            except InputError as e:
                finish(i, e)
    else:
        import multiprocessing as mp

        # spawn: numba's thread pools do not survive fork safely.
        with ProcessPoolExecutor(workers, mp_context=mp.get_context("spawn"), initializer=_worker_init) as ex:
            futures = {ex.submit(_write_one, *a): i for i, a in zip(todo, args, strict=True)}
            for fut in as_completed(futures):
                err = fut.exception()
                if err is not None and not isinstance(err, InputError):
                    for f in futures:
                        f.cancel()
                    raise err
                finish(futures[fut], err)
    seconds = time.perf_counter() - t0
    total = sum(p.stat().st_size for p in list_sequences(root))
    return DatasetReport(
        root=root,
        written=len(todo) - len(failed),
        skipped=skipped,
        failed=failed,
        seconds=seconds,
        bytes_total=total,
    )
