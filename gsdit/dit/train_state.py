"""The run folder of GS-DiT training: where a run lives, its resumable checkpoints, and resuming one.

``RUN/checkpoints/checkpoint-STEP/`` holds accelerate's state (model safetensors, optimiser, LR scheduler,
RNG; accelerate reads them with ``weights_only=True``) beside ``train_state.json`` (the run position and
the EMA's scalars) and ``ema.safetensors`` (the EMA's shadow parameters). A checkpoint is written under a
``.partial`` name and renamed when whole.

Resuming a run folder takes its newest *intact* checkpoint (:func:`checkpoint_problem`): a truncated or
unreadable newer one is skipped with a warning. A checkpoint folder named explicitly must be intact.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import shutil
import struct
import time
import zipfile
from pathlib import Path

from gsdit.dit.config import RESUMABLE_CHANGES, TrainConfig, load_config
from gsdit.errors import InputError
from gsdit.utils.names import safe_name

__all__ = [
    "STATE_FILE",
    "EMA_FILE",
    "TrainState",
    "save_run_state",
    "load_run_state",
    "checkpoint_problem",
    "resolve_run",
    "check_resume_config",
    "save_checkpoint",
]

logger = logging.getLogger(__name__)

STATE_FILE = "train_state.json"  # position of the run (+ the EMA's scalars), per checkpoint
EMA_FILE = "ema.safetensors"  # the EMA's shadow parameters


class TrainState:
    """Position of the run, saved with each checkpoint as JSON (:func:`save_run_state`)."""

    def __init__(self) -> None:
        self.global_step = 0  # optimiser steps done
        self.micro_step = 0  # micro-batches done (per process)

    def state_dict(self) -> dict:
        return {"global_step": self.global_step, "micro_step": self.micro_step}

    def load_state_dict(self, d: dict) -> None:
        self.global_step, self.micro_step = int(d["global_step"]), int(d["micro_step"])


def save_run_state(folder: Path, state: TrainState, ema) -> None:
    """The run position and the EMA beside accelerate's state, as JSON and safetensors (no pickle).

    accelerate pickles objects registered with ``register_for_checkpointing`` and reads them back with
    ``weights_only=False``; keeping them out of it means resuming never unpickles anything (accelerate
    reads its own files with ``weights_only=True``).
    """
    from safetensors.torch import save_file

    doc = {"format": "gsdit-dit-train-state", "version": 1, **state.state_dict()}
    if ema is not None:
        sd = dict(ema.state_dict())
        shadow = sd.pop("shadow_params")
        save_file(
            {f"shadow.{i:05d}": t.detach().cpu().contiguous() for i, t in enumerate(shadow)},
            folder / EMA_FILE,
        )
        doc["ema"] = sd
    (folder / STATE_FILE).write_text(json.dumps(doc, indent=1) + "\n")


def load_run_state(folder: Path, state: TrainState, ema, device) -> None:
    """Inverse of :func:`save_run_state`; a one-line :class:`InputError` if the files are not there."""
    from safetensors.torch import load_file

    f = folder / STATE_FILE
    if not f.is_file():
        raise InputError(
            f"resume: {folder} has no {STATE_FILE} (a checkpoint of an older gsdit, whose run state is "
            "pickled; it is not resumed, to avoid unpickling)"
        )
    try:
        doc = json.loads(f.read_text())
        state.load_state_dict(doc)
    except (ValueError, KeyError, TypeError) as e:
        raise InputError(f"resume: cannot read {f} ({type(e).__name__}: {e})") from None
    if ema is None:
        return
    if "ema" not in doc or not (folder / EMA_FILE).is_file():
        raise InputError(f"resume: {folder} holds no EMA state, but ema is on")
    try:
        tensors = load_file(str(folder / EMA_FILE))
        shadow = [tensors[f"shadow.{i:05d}"].to(device) for i in range(len(tensors))]
    except Exception as e:  # noqa: BLE001 - a damaged file, whatever the safetensors error
        raise InputError(f"resume: cannot read {folder / EMA_FILE} ({' '.join(str(e).split())})") from None
    if len(shadow) != len(ema.shadow_params) or any(
        a.shape != b.shape for a, b in zip(shadow, ema.shadow_params, strict=True)
    ):
        raise InputError(f"resume: {folder / EMA_FILE} does not match the model's parameters")
    ema.load_state_dict({**doc["ema"], "shadow_params": shadow})


# ---------------------------------------------------------------------------------------------- integrity
def _safetensors_problem(f: Path) -> str | None:
    """Why a safetensors file is not whole (its header's data must end exactly at the end of the file)."""
    size = f.stat().st_size
    with f.open("rb") as fh:
        head = fh.read(8)
        if len(head) < 8:
            return "truncated header"
        (n,) = struct.unpack("<Q", head)
        if n > size - 8 or n > 100_000_000:
            return "truncated header"
        try:
            header = json.loads(fh.read(n))
        except ValueError:
            return "unreadable header"
    ends = [v["data_offsets"][1] for k, v in header.items() if k != "__metadata__" and isinstance(v, dict)]
    if 8 + n + max(ends, default=0) != size:
        return f"{size} bytes where its header describes {8 + n + max(ends, default=0)}"
    return None


def _zip_problem(f: Path) -> str | None:
    """Why a torch.save (zip) file is not whole: no central directory, or members beyond its end."""
    size = f.stat().st_size
    try:
        with zipfile.ZipFile(f) as z:
            if any(i.header_offset + i.compress_size > size for i in z.infolist()):
                return "truncated"
    except (zipfile.BadZipFile, OSError, ValueError):
        return "truncated or not a torch file"
    return None


def _rng_problem(f: Path) -> str | None:
    """Why accelerate's RNG-state pickle ``random_states_<rank>.pkl`` is not plain RNG state.

    It is read as accelerate reads it, ``torch.load(weights_only=True)`` with accelerate's numpy allow-list
    (a restricted unpickler: nothing is called). accelerate itself swallows a failure there ("Could not load
    random states") and resumes with other random numbers, which breaks "a resumed run gives the same next
    losses" without a word; here it makes the checkpoint damaged.
    """
    import pickle

    from accelerate.utils import load

    try:
        states = load(f, map_location="cpu")
    except (pickle.UnpicklingError, RuntimeError, OSError, EOFError, ValueError, AttributeError) as e:
        return f"not plain RNG state ({type(e).__name__})"
    if not isinstance(states, dict) or not {"random_state", "numpy_random_seed", "torch_manual_seed"} <= set(
        states
    ):
        return "not plain RNG state (missing entries)"
    return None


def checkpoint_problem(ckpt: Path) -> str | None:
    """None when ``ckpt`` looks whole, else a short reason (no or unreadable run state, a truncated file,
    an RNG-state pickle that is not plain RNG state).

    Nothing is unpickled without restriction: safetensors headers are read as JSON, torch files (zip
    archives) by their directory, accelerate's RNG states with ``weights_only=True`` (:func:`_rng_problem`);
    the tensors themselves are read by accelerate on resume.
    """
    f = ckpt / STATE_FILE
    if not f.is_file():
        return f"no {STATE_FILE}"
    try:
        TrainState().load_state_dict(json.loads(f.read_text()))
    except (ValueError, KeyError, TypeError):
        return f"unreadable {STATE_FILE}"
    for p in sorted(ckpt.rglob("*")):
        if not p.is_file():
            continue
        why = None
        if p.suffix == ".safetensors":
            why = _safetensors_problem(p)
        elif p.suffix in (".bin", ".pkl", ".pt", ".pth"):  # torch.save writes zip archives
            why = _zip_problem(p)
            if why is None and p.name.startswith("random_states_") and p.suffix == ".pkl":
                why = _rng_problem(p)
        if why:
            return f"{p.relative_to(ckpt)}: {why}"
    return None


def _checkpoints(run: Path) -> list[Path]:
    ckpts = sorted((run / "checkpoints").glob("checkpoint-*")) if (run / "checkpoints").is_dir() else []
    return [c for c in ckpts if c.is_dir() and not c.name.endswith(".partial")]


def resolve_run(cfg: TrainConfig) -> tuple[Path, Path | None]:
    """(run folder, checkpoint to resume or None) of a config; refuses a run name that is not a plain name."""
    if cfg.resume:
        p = Path(cfg.resume).expanduser()
        if not p.is_dir():
            raise InputError(f"resume={cfg.resume}: no such run or checkpoint folder")
        if p.name.startswith("checkpoint-"):
            why = checkpoint_problem(p)
            if why:
                raise InputError(
                    f"resume={cfg.resume}: checkpoint {p.name} is damaged ({why}); resume the run "
                    f"folder {p.parent.parent} to take its newest intact checkpoint"
                )
            return p.parent.parent, p
        ckpts = _checkpoints(p)
        if not ckpts:
            raise InputError(f"resume={cfg.resume}: no checkpoints/checkpoint-* folder there")
        skipped = []
        for c in reversed(ckpts):
            why = checkpoint_problem(c)
            if why is None:
                for d, reason in skipped:
                    logger.warning("resume: skipping damaged checkpoint %s (%s)", d, reason)
                return p, c
            skipped.append((c, why))
        raise InputError(
            f"resume={cfg.resume}: every checkpoint there is damaged "
            f"(newest: {ckpts[-1].name}, {skipped[0][1]})"
        )
    name = safe_name(cfg.run_name or f"{cfg.preset_name}-{time.strftime('%Y%m%d-%H%M%S')}", "run_name")
    run = Path(cfg.output_dir).expanduser() / name
    if (run / "checkpoints").is_dir() and any((run / "checkpoints").iterdir()):
        raise InputError(f"run folder {run} already has checkpoints; pass resume={run} to continue it")
    return run, None


def check_resume_config(cfg: TrainConfig, run: Path) -> None:
    """A resumed run must keep everything its trajectory depends on (RESUMABLE_CHANGES may differ)."""
    saved_file = run / "config.yaml"
    if not saved_file.is_file():
        return
    saved = load_config(saved_file)
    diff = {
        f.name: (getattr(saved, f.name), getattr(cfg, f.name))
        for f in dataclasses.fields(TrainConfig)
        if f.name not in RESUMABLE_CHANGES and getattr(saved, f.name) != getattr(cfg, f.name)
    }
    if diff:
        raise InputError(f"resume={run}: config differs from the run's config.yaml (run, now): {diff}")


def save_checkpoint(accelerator, run: Path, state: TrainState, ema, limit: int | None) -> None:
    """accelerate state and :func:`save_run_state` into checkpoints/checkpoint-STEP, written under a
    .partial name then renamed."""
    step = state.global_step
    ckpts = run / "checkpoints"
    final = ckpts / f"checkpoint-{step:07d}"
    tmp = ckpts / f"checkpoint-{step:07d}.partial"
    if accelerator.is_main_process:
        shutil.rmtree(tmp, ignore_errors=True)
        tmp.mkdir(parents=True)
    accelerator.wait_for_everyone()
    accelerator.save_state(str(tmp))
    if accelerator.is_main_process:
        save_run_state(tmp, state, ema)
    accelerator.wait_for_everyone()
    if accelerator.is_main_process:
        shutil.rmtree(final, ignore_errors=True)
        tmp.rename(final)
        if limit is not None:
            for old in _checkpoints(run)[:-limit]:
                shutil.rmtree(old, ignore_errors=True)
        logger.info("saved %s", final)
    accelerator.wait_for_everyone()
