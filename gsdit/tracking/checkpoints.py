"""Checkpoints of a tracker training run: ``RUN/checkpoints/step-NNNNNNN/`` (see :mod:`gsdit.tracking.train`).

A checkpoint folder holds ``model.safetensors`` (the network), ``optimizer.pt`` (optimiser and schedule
state, tensors only: read with ``weights_only=True``) and ``state.json`` (step and elapsed time). It is
written atomically; the newest two are kept.

Resuming (:func:`load_latest_checkpoint`) takes the newest checkpoint that reads back completely. A newer
one that does not (a truncated or corrupt file, e.g. after a full disk) is renamed to
``step-NNNNNNN.corrupt`` (kept, not deleted) with a logged warning, and training resumes from the intact
one before it. When no checkpoint is intact, :class:`InputError` names the newest one and nothing is
changed.
"""

from __future__ import annotations

import json
import logging
import math
import os
import pickle
import shutil
from pathlib import Path

import torch

from gsdit.errors import InputError
from gsdit.io.atomic import atomic_dir

__all__ = ["list_checkpoints", "save_checkpoint", "load_latest_checkpoint"]

logger = logging.getLogger(__name__)

KEEP = 2  # checkpoints kept after each save


def list_checkpoints(out: Path) -> list[Path]:
    """The run's checkpoint folders, oldest first."""
    return sorted((Path(out) / "checkpoints").glob("step-*[0-9]"))


def save_checkpoint(out: Path, net: torch.nn.Module, opt, sched, step: int, elapsed: float) -> None:
    """Write ``step-{step:07d}`` atomically, then drop all but the newest :data:`KEEP` checkpoints."""
    from safetensors.torch import save_file

    with atomic_dir(Path(out) / "checkpoints" / f"step-{step:07d}") as tmp:
        save_file(
            {k: v.detach().cpu().contiguous() for k, v in net.state_dict().items()},
            str(tmp / "model.safetensors"),
        )
        torch.save({"optimizer": opt.state_dict(), "scheduler": sched.state_dict()}, tmp / "optimizer.pt")
        (tmp / "state.json").write_text(json.dumps({"step": step, "elapsed_s": elapsed}) + "\n")
    for old in list_checkpoints(out)[:-KEEP]:
        shutil.rmtree(old, ignore_errors=True)


def _read_checkpoint(ckpt: Path, net: torch.nn.Module) -> tuple[dict, dict, int, float]:
    """(model state, optimiser file, step, elapsed) of ``ckpt``; InputError when any part is unreadable."""
    from safetensors import SafetensorError
    from safetensors.torch import load_file

    try:
        model = load_file(str(ckpt / "model.safetensors"))
    except (SafetensorError, OSError) as e:
        raise InputError(f"model.safetensors unreadable ({' '.join(str(e).split())[:120]})") from None
    expected = net.state_dict()
    if set(model) != set(expected) or any(
        tuple(model[k].shape) != tuple(v.shape) for k, v in expected.items()
    ):
        raise InputError("model.safetensors does not match the network of this config")
    bad = next((k for k, v in model.items() if v.is_floating_point() and not bool(v.isfinite().all())), None)
    if bad is not None:
        raise InputError(f"model.safetensors holds non-finite values in {bad}")
    try:
        opt = torch.load(ckpt / "optimizer.pt", map_location="cpu", weights_only=True)
    except (pickle.UnpicklingError, RuntimeError, EOFError, OSError, ValueError) as e:
        raise InputError(f"optimizer.pt unreadable ({type(e).__name__})") from None
    if not isinstance(opt, dict) or not {"optimizer", "scheduler"} <= set(opt):
        raise InputError("optimizer.pt lacks the optimizer and scheduler states")
    try:
        state = json.loads((ckpt / "state.json").read_text())
        step, elapsed = int(state["step"]), float(state["elapsed_s"])
    except (OSError, ValueError, TypeError, KeyError) as e:
        raise InputError(f"state.json unreadable ({type(e).__name__})") from None
    if step < 1 or not math.isfinite(elapsed):
        raise InputError(f"state.json has step {step}, elapsed_s {elapsed}")
    return model, opt, step, elapsed


def load_latest_checkpoint(
    out: Path, net: torch.nn.Module, opt, sched, set_aside: bool = True
) -> tuple[int, float]:
    """Load the newest intact checkpoint into ``net``, ``opt`` and ``sched``; returns (step, elapsed_s).

    (0, 0.0) when the run has no checkpoint. Newer unreadable checkpoints are set aside as
    ``*.corrupt`` once an intact one is found (module docstring; only with ``set_aside``: the main
    process of a multi-process run); if none is intact, InputError.
    """
    ckpts = list_checkpoints(out)
    broken: list[tuple[Path, str]] = []
    for ckpt in reversed(ckpts):
        try:
            model, st, step, elapsed = _read_checkpoint(ckpt, net)
            net.load_state_dict(model, strict=True)
            opt.load_state_dict(st["optimizer"])
            sched.load_state_dict(st["scheduler"])
        except (InputError, KeyError, ValueError, RuntimeError) as e:
            broken.append((ckpt, str(e).splitlines()[0] if str(e) else type(e).__name__))
            continue
        for bad, why in broken:
            if not set_aside:
                continue
            aside, n = bad.with_name(bad.name + ".corrupt"), 1
            while aside.exists():
                aside, n = bad.with_name(f"{bad.name}.corrupt{n}"), n + 1
            os.replace(bad, aside)
            logger.warning(
                "checkpoint %s is unreadable (%s): moved to %s; resuming from %s", bad, why, aside, ckpt
            )
        return step, elapsed
    if broken:
        bad, why = broken[0]
        raise InputError(
            f"{bad}: checkpoint unreadable ({why}) and no intact earlier one; move it away to restart"
        )
    return 0, 0.0
