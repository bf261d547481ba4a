"""GS-DiT training loop (accelerate), resumable checkpoints, export and generation, on tiny components."""

from __future__ import annotations

import csv
import importlib.util
import json
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
from paths import REPO

from gsdit.dit.checkpoint import load_gsdit_transformer, read_meta
from gsdit.dit.generate import generate_from_guidance
from gsdit.dit.pipeline import GSDiTPipeline
from gsdit.dit.train import train_dit
from gsdit.errors import InputError

# 6 clips, batch 1, 2 micro-steps per optimiser step: 3 steps per epoch, so stopping at step 2 stops mid-epoch
# and resuming to step 5 crosses an epoch boundary.
SMALL = dict(
    height=32,
    width=32,
    num_frames=9,
    synthetic_samples=6,
    train_batch_size=1,
    gradient_accumulation_steps=2,
    tiny_num_layers=1,
    checkpointing_steps=2,
    caption_dropout=0.5,
    final_sample=False,
)


def _losses(run: Path) -> dict[int, str]:
    with (run / "logs" / "train_log.csv").open() as f:
        return {int(r["step"]): r["loss"] for r in csv.DictReader(f)}


def test_resuming_gives_the_same_next_losses_and_weights(tmp_path):
    # a cosine schedule past its warm-up: the resumed run must also restore the LR scheduler
    ov = dict(SMALL, output_dir=str(tmp_path), max_train_steps=5, lr_warmup_steps=1)
    full = train_dit("tiny-cpu", dict(ov, run_name="full"))
    part = train_dit("tiny-cpu", dict(ov, run_name="part", stop_after_steps=2))  # "interrupted" at step 2
    assert sorted(_losses(part)) == [1, 2] and not (part / "final").exists()
    ckpt = part / "checkpoints" / "checkpoint-0000002"
    # The run position and the EMA are JSON + safetensors: nothing there is unpickled on resume
    # (accelerate pickles registered custom objects and reads them with weights_only=False).
    assert json.loads((ckpt / "train_state.json").read_text())["global_step"] == 2
    assert (ckpt / "ema.safetensors").is_file() and not list(ckpt.glob("custom_checkpoint_*"))
    with pytest.raises(InputError, match="learning_rate"):
        train_dit("tiny-cpu", dict(ov, resume=str(part), learning_rate=1.0))
    resumed = train_dit("tiny-cpu", dict(ov, resume=str(part)))
    assert resumed == part
    want, got = _losses(full), _losses(resumed)
    assert sorted(got) == [1, 2, 3, 4, 5]
    assert got == want  # the next losses after resuming are those of the uninterrupted run
    a, _ = load_gsdit_transformer(full / "final")
    b, _ = load_gsdit_transformer(resumed / "final")
    for (name, pa), (_, pb) in zip(a.state_dict().items(), b.state_dict().items(), strict=True):
        assert torch.equal(pa, pb), name  # optimiser, LR schedule and EMA were restored too
    with pytest.raises(InputError, match="already has checkpoints"):
        train_dit("tiny-cpu", dict(ov, run_name="part"))
    # A checkpoint without the JSON run state (an older gsdit's) is refused with one line.
    last = sorted((part / "checkpoints").glob("checkpoint-*"))[-1]
    (last / "train_state.json").unlink()
    with pytest.raises(InputError, match="train_state.json"):
        train_dit("tiny-cpu", dict(ov, resume=str(last)))


def test_tiny_cpu_run_writes_logs_curve_checkpoint_and_sample(tmp_path):
    run = train_dit(
        "tiny-cpu",
        dict(
            SMALL,
            output_dir=str(tmp_path),
            run_name="r",
            max_train_steps=30,
            checkpointing_steps=10,
            final_sample=True,
            sample_steps=2,
            log_every=5,
        ),
    )
    losses = _losses(run)
    assert sorted(losses) == [5, 10, 15, 20, 25, 30] and all(np.isfinite(float(v)) for v in losses.values())
    assert (run / "loss_curve.png").stat().st_size > 1000 and (run / "sample.mp4").stat().st_size > 0
    assert sorted(p.name for p in (run / "checkpoints").iterdir()) == [
        "checkpoint-0000020",
        "checkpoint-0000030",
    ]
    meta = read_meta(run / "final")
    assert meta is not None and meta.guidance_encoding == "single"
    pipe = GSDiTPipeline.from_pretrained(run / "final")
    assert pipe.transformer.config.in_channels == 2 * pipe.vae.config.latent_channels
    assert (run / "config.yaml").is_file() and (run / "cache" / "manifest.json").is_file()
    ev = json.loads((run / "final_eval.json").read_text())
    assert ev["clips"] == 6 and np.isfinite(ev["guidance"]) and np.isfinite(ev["zero_guidance"])


def _load_script(name: str):
    spec = importlib.util.spec_from_file_location(name, REPO / "benchmarks" / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    spec.loader.exec_module(mod)
    return mod


def test_make_tiny_dit_then_generate_end_to_end(tmp_path):
    out = tmp_path / "tiny_dit"
    assert _load_script("make_tiny_dit").main(["--out", str(out)]) == 0
    assert json.loads((out / "gsdit.json").read_text())["format"] == "gsdit-dit"
    rng = np.random.default_rng(0)
    videos = [
        rng.integers(0, 256, (9, 32, 48, 3), dtype=np.uint8),
        rng.integers(0, 256, (17, 48, 32, 3), np.uint8),
    ]
    frames = generate_from_guidance(
        videos, out, prompt=["a dog", "a cat"], num_inference_steps=2, device="cpu"
    )
    assert [f.shape for f in frames] == [(9, 32, 48, 3), (17, 48, 32, 3)] and all(
        f.dtype == np.uint8 for f in frames
    )
    # any frame count: 8 frames are padded to one 9-frame window and trimmed back (gsdit.dit.long)
    eight = generate_from_guidance(
        [np.zeros((8, 32, 32, 3), np.uint8)], out, num_inference_steps=1, device="cpu"
    )
    assert eight[0].shape == (8, 32, 32, 3)
    with pytest.raises(InputError, match="guidance video 0"):
        generate_from_guidance([np.zeros((9, 30, 32, 3), np.uint8)], out, num_inference_steps=1, device="cpu")
    with pytest.raises(InputError, match="uint8"):
        generate_from_guidance([np.zeros((9, 32, 32, 3), np.float32)], out, device="cpu")
    with pytest.raises(InputError, match="does not exist"):
        generate_from_guidance(videos, tmp_path / "missing", device="cpu")
