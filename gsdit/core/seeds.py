"""Seed ranges and fixed evaluation settings: the one place that keeps training and evaluation apart.

Every synthetic sequence is :func:`gsdit.synth.dataset.sequence_scene` of one integer *scene seed*.

- **Held-out evaluation seeds** are ``0 .. 999`` (:data:`EVAL_SEEDS`). No training set may use them.
  The committed benchmark set is the first :data:`BENCHMARK_SYNTH_NUM` of them (seeds 0..7,
  :data:`BENCHMARK_SYNTH_SEEDS`), :data:`BENCHMARK_SYNTH_FRAMES` frames at
  :data:`BENCHMARK_SYNTH_SIZE`² pixels.
- **Training seeds** start at :data:`TRAIN_BASE_SEED` = 1,000,000: sequence i of a training set written by
  ``gsdit synth dataset`` uses scene seed ``base_seed + i`` (default ``base_seed`` = TRAIN_BASE_SEED), and
  the generator refuses a ``base_seed`` that would reach into the evaluation range.
- **GS-DiT synthetic pairs** (``gsdit dit pairs --synth``) start at :data:`DIT_PAIRS_BASE_SEED` = 2,000,000,
  inside the training range and apart from D3D-PT's sequences.
- Evaluation queries of dense ground truth are a fixed random subset of :data:`EVAL_NUM_QUERIES` query-frame
  pixels per video, drawn with ``numpy.random.default_rng((EVAL_QUERY_SEED, video_seed))``.
"""

from __future__ import annotations

from gsdit.errors import InputError

__all__ = [
    "EVAL_SEEDS",
    "TRAIN_BASE_SEED",
    "DIT_PAIRS_BASE_SEED",
    "BENCHMARK_SYNTH_NUM",
    "BENCHMARK_SYNTH_SEEDS",
    "BENCHMARK_SYNTH_FRAMES",
    "BENCHMARK_SYNTH_SIZE",
    "EVAL_QUERY_SEED",
    "EVAL_NUM_QUERIES",
    "EVAL_RASTER_HW",
    "RGBD_CLIP_FRAMES",
    "check_train_seeds",
]

EVAL_SEEDS = range(0, 1000)
"""Scene seeds reserved for held-out evaluation."""

TRAIN_BASE_SEED = 1_000_000
"""Scene seed of training sequence 0; sequence i uses TRAIN_BASE_SEED + i."""

DIT_PAIRS_BASE_SEED = 2_000_000
"""Scene seed of synthetic GS-DiT pair 0 (inside the training range, apart from D3D-PT's sequences)."""

BENCHMARK_SYNTH_NUM = 8
BENCHMARK_SYNTH_SEEDS = tuple(EVAL_SEEDS[:BENCHMARK_SYNTH_NUM])
"""The fixed held-out synthetic benchmark set (seeds 0..7)."""
BENCHMARK_SYNTH_FRAMES = 24
BENCHMARK_SYNTH_SIZE = 256

EVAL_QUERY_SEED = 20250301
"""Seed of the query subsets drawn from dense ground truth (combined with the video's seed)."""
EVAL_NUM_QUERIES = 1024
"""Query points per video drawn from dense ground truth."""

EVAL_RASTER_HW = (256, 256)
"""Raster of the 2D TAP-Vid metrics (the official evaluation resizes every video to 256×256)."""

RGBD_CLIP_FRAMES = 24
"""The RGB-D recording is evaluated as consecutive clips of this many frames, query frame = first frame."""


def check_train_seeds(base_seed: int, num: int) -> None:
    """Raise :class:`InputError` if training seeds ``base_seed .. base_seed + num − 1`` meet EVAL_SEEDS."""
    lo, hi = int(base_seed), int(base_seed) + int(num) - 1
    if num > 0 and lo <= EVAL_SEEDS.stop - 1 and hi >= EVAL_SEEDS.start:
        raise InputError(
            f"--base-seed {base_seed} with {num} sequences uses seeds {lo}..{hi}, which overlap the held-out "
            f"evaluation seeds {EVAL_SEEDS.start}..{EVAL_SEEDS.stop - 1}; use seeds >= {TRAIN_BASE_SEED}"
        )
