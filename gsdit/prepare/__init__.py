"""``gsdit prepare``: GS-DiT training pairs for a whole corpus, on Ray Data (resumable, fault-isolated).

    from gsdit.dit.pair_options import PairOptions
    from gsdit.prepare import PrepareConfig, prepare, discover, run_local

    result = prepare("clips/", "pairs/", PrepareConfig(PairOptions(frames=49, size="320x512"))) # embedded Ray
    result = prepare("manifest.jsonl", "/shared/pairs", address="auto", stages=["track:gpus=1"])

Modules: :mod:`~gsdit.prepare.sources` (SOURCE → clip items), :mod:`~gsdit.prepare.stages` (the per-clip
stage functions and :func:`run_local`, the single-process reference), :mod:`~gsdit.prepare.engine` (the Ray
Data pipeline over those stages), :mod:`~gsdit.prepare.records` (done / failure records, the plan of a
rerun), :mod:`~gsdit.prepare.cluster` (embedded Ray or ``--address``), :mod:`~gsdit.prepare.run` (the
driver). docs/prepare.md has the layout, the exit codes and a resource plan for GPU clusters.
"""

from gsdit.prepare.config import STAGES, PrepareConfig, StageResources, default_resources, parse_stage_options
from gsdit.prepare.records import plan_run
from gsdit.prepare.run import PrepareResult, prepare
from gsdit.prepare.sources import discover
from gsdit.prepare.stages import StageFailure, run_local

__all__ = [
    "STAGES",
    "PrepareConfig",
    "StageResources",
    "default_resources",
    "parse_stage_options",
    "PrepareResult",
    "prepare",
    "discover",
    "plan_run",
    "run_local",
    "StageFailure",
]
