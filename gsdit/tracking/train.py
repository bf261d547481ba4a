"""Training D3D-PT (and its RGBD-RAFT ablation) with accelerate: this CPU or many GPUs (DDP), unchanged.

    gsdit train tracker --config cpu-small --data data/gsdit-synth-train --out runs/d3dpt
    accelerate launch --multi_gpu --num_processes 8 -m gsdit.tracking.train \
        --config paper --data DATA --out RUN

Each sample is one training sequence (:class:`gsdit.tracking.dataset.SynthTrackingDataset`: crop, flip,
colour jitter and the depth corruptions switched on) with its query frame as the reference and
``targets`` random other frames. The initial tracks come from the real initialiser
(:func:`gsdit.tracking.init.dense_init`, chained LK on the augmented frames), so training sees the same
initialisation errors as inference. The sequence loss over the N iterations (RAFT eq. 7, γ = 0.8)

    L = Σ_i γ^(N−i−1) [ |x_i − x*|₁ (weight 1 visible, ``occluded_weight`` occluded)
                        + w_v BCE(v_i, v*) + w_d |ℓ_i − log(s·d*)| ]

(BCE over the points inside the frame: the predictor marks points that leave it occluded by rule, so the
network need not learn where the image border is.) Crops: each sample is re-cropped to a random square
of ``crop_sizes`` (multi-scale, so the network does not learn one correlation-pyramid coverage — trained on
128² crops alone it marks most points of a 256² video occluded).

with d* the exact target depth in the corrupted input's global scale s (the network cannot know the true
scale of a depth it is given). Run folder::

    RUN/config.json                         the resolved TrainConfig
    RUN/checkpoints/step-0000500/           model.safetensors, optimizer.pt (tensors only), state.json
    RUN/train_log.csv                       step, loss, flow/vis/depth terms, EPE (means over the
                                            log_every steps up to ``step``), lr, elapsed_s
    RUN/loss_curve.png
    RUN/final.safetensors, RUN/final.json   the trained network (load with
                                            gsdit.tracking.weights.load_weights)

A run resumes from its newest intact checkpoint when started again with the same ``--out`` (model,
optimiser, schedule and data position; the data order is a function of (seed, epoch)); an unreadable newer
checkpoint is set aside with a warning (:mod:`gsdit.tracking.checkpoints`). The options are checked
(:meth:`TrainConfig.__post_init__`) before anything is written. ``data`` defaults to the relative folder
``data/gsdit-synth-train`` (of the working directory), where ``gsdit synth dataset --out`` is usually
pointed.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import json
import logging
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F

from gsdit.core.depth import valid_depth
from gsdit.errors import InputError
from gsdit.tracking.checkpoints import load_latest_checkpoint, save_checkpoint
from gsdit.tracking.dataset import SynthTrackingDataset, crop_tracks
from gsdit.tracking.init import dense_init
from gsdit.tracking.model import D3DPT, D3DPTConfig
from gsdit.tracking.options import check_number
from gsdit.tracking.weights import save_weights
from gsdit.utils.curves import plot_curves
from gsdit.utils.overrides import parse_overrides
from gsdit.utils.progress import make_progress

__all__ = [
    "TrainConfig",
    "PRESETS",
    "PairDataset",
    "sequence_loss",
    "train_tracker",
    "plot_loss_curve",
    "main",
]

logger = logging.getLogger(__name__)


@dataclass
class TrainConfig:
    variant: str = "d3dpt"
    data: str = "data/gsdit-synth-train"  # relative to the working directory
    out: str = "runs/d3dpt"
    crop: tuple[int, int] = (256, 256)  # the dataset's crop (its frames are 256×256)
    crop_sizes: tuple[int, ...] = (128, 192, 256)  # multi-scale: each sample is re-cropped to one of these
    sequences_per_batch: int = 1  # per process
    targets: int = 4  # target frames per sequence
    steps: int = 1000
    lr: float = 4e-4
    weight_decay: float = 1e-5
    pct_start: float = 0.05
    grad_clip: float = 1.0
    iters: int = 5
    gamma: float = 0.8
    occluded_weight: float = 0.5
    vis_weight: float = 1.0
    depth_weight: float = 10.0
    max_flow_error: float = 64.0  # px: per-pixel L1 is clipped here (far out-of-frame points)
    init_stride: int = 4
    num_workers: int = 1
    threads: int = 0  # torch threads on CPU (0: torch's default)
    save_every: int = 200
    log_every: int = 10
    seed: int = 0
    model: dict = field(default_factory=dict)  # D3DPTConfig overrides

    def __post_init__(self) -> None:
        self._check_values()
        self.crop = (int(self.crop[0]), int(self.crop[1]))
        if self.crop[0] % 8 or self.crop[1] % 8:
            raise InputError(f"crop must be a multiple of 8, got {self.crop}")
        self.crop_sizes = tuple(int(c) for c in (self.crop_sizes or ()))
        for c in self.crop_sizes:
            if c % 8 or c > min(self.crop):
                raise InputError(f"crop_sizes must be multiples of 8 within crop {self.crop}, got {c}")
        if len(self.crop_sizes) > 1 and self.sequences_per_batch != 1:
            raise InputError("several crop_sizes need sequences_per_batch=1 (a batch shares one size)")

        self.model_config()  # a bad model override fails here, before the run folder is touched

    def _check_values(self) -> None:
        """Every scalar option of the right type and range: InputError naming the option otherwise."""
        if self.variant not in VARIANTS:
            raise InputError(f"{_WHAT} variant must be one of {', '.join(VARIANTS)}")
        for name in ("data", "out"):
            if not isinstance(getattr(self, name), str | Path) or not str(getattr(self, name)):
                raise InputError(f"{_WHAT} {name} must be a non-empty path")
        if not isinstance(self.model, dict):
            raise InputError(f"{_WHAT} model must be an object, got {self.model!r}")
        for name, (integer, lo, hi, lo_open) in _RANGES.items():
            setattr(self, name, check_number(_WHAT, name, getattr(self, name), integer, lo, hi, lo_open))
        for name in ("crop", "crop_sizes"):
            v = getattr(self, name)
            if not isinstance(v, list | tuple) or not all(isinstance(c, int) and c > 0 for c in v):
                raise InputError(f"{_WHAT} {name} must be a list of positive integers, got {v!r}")
        if len(self.crop) != 2:
            raise InputError(f"{_WHAT} crop must be [height, width], got {self.crop!r}")

    def model_config(self) -> D3DPTConfig:
        try:
            return D3DPTConfig(**{"variant": self.variant, "iters": self.iters, **self.model})
        except (TypeError, ValueError) as e:
            raise InputError(f"{_WHAT} model: {e}") from None


VARIANTS = ("d3dpt", "rgbd_raft")
_WHAT = "tracker training option"
# option: (integer, lower bound, upper bound or None, lower bound excluded)
_RANGES: dict[str, tuple[bool, float, float | None, bool]] = {
    **{k: (True, 1, None, False) for k in ("sequences_per_batch", "targets", "steps", "iters")},
    **{k: (True, 1, None, False) for k in ("init_stride", "save_every", "log_every")},
    **{k: (True, 0, None, False) for k in ("num_workers", "threads", "seed")},
    **{k: (False, 0.0, None, True) for k in ("lr", "grad_clip", "max_flow_error")},
    **{k: (False, 0.0, None, False) for k in ("weight_decay", "occluded_weight", "vis_weight")},
    "depth_weight": (False, 0.0, None, False),
    **{k: (False, 0.0, 1.0, True) for k in ("pct_start", "gamma")},
}


PRESETS: dict[str, dict] = {
    # What trains here on 2 cores: ~70 min for d3dpt, ~55 min for rgbd_raft with one thread each, both
    # at once (weights/README.md).
    "cpu-small": {},
    # The paper's setting (GS-DiT §4): 512×512 crops, batch 64, lr 1e-4, 500k iterations on 8 GPUs.
    "paper": dict(
        crop=(512, 512),
        crop_sizes=(),
        sequences_per_batch=2,  # × 4 targets × 8 GPUs = 64 pairs
        targets=4,
        steps=500_000,
        lr=1e-4,
        iters=12,
        num_workers=8,
        save_every=5000,
        log_every=100,
        model=dict(feature_dim=256, context_dim=128, hidden_dim=128, motion_dim=128, widths=(64, 96, 128)),
    ),
}


def resolve_config(preset: str, overrides: dict | None = None) -> TrainConfig:
    if preset not in PRESETS:
        raise InputError(f"unknown tracker preset {preset!r}; choose one of {', '.join(PRESETS)}")
    kw = dict(PRESETS[preset])
    names = {f.name for f in dataclasses.fields(TrainConfig)}
    for k, v in (overrides or {}).items():
        if k not in names:
            raise InputError(f"unknown tracker training option {k!r}; known: {', '.join(sorted(names))}")
        kw[k] = v
    return TrainConfig(**kw)


class PairDataset(torch.utils.data.Dataset):
    """Reference + ``targets`` target frames of each augmented sequence, with LK initial tracks."""

    def __init__(self, cfg: TrainConfig) -> None:
        self.base = SynthTrackingDataset(cfg.data, crop=cfg.crop, augment=True, seed=cfg.seed)
        self.targets, self.stride, self.seed = cfg.targets, cfg.init_stride, cfg.seed
        self.crop_sizes = cfg.crop_sizes

    def set_epoch(self, epoch: int) -> None:
        self.base.set_epoch(epoch)

    def __len__(self) -> int:
        return len(self.base)

    def __getitem__(self, index: int) -> dict[str, torch.Tensor]:
        it = self.base[index]
        T = it["frames"].shape[0]
        q = int(it["query_frame"])
        rng = np.random.default_rng((self.seed, self.base.epoch, int(index), 1))
        if self.crop_sizes:  # multi-scale: a random square crop of one of the sizes
            c = int(self.crop_sizes[rng.integers(len(self.crop_sizes))])
            H, W = it["frames"].shape[-2:]
            y0, x0 = int(rng.integers(0, H - c + 1)), int(rng.integers(0, W - c + 1))
            arrays = {k: it[k].numpy() for k in ("depth", "tracks_depth")}
            arrays["frames"] = it["frames"].numpy().transpose(0, 2, 3, 1)  # [T, H, W, 3] like the others
            xy, vis, arrays = crop_tracks(
                it["tracks_xy"].numpy(), it["tracks_visible"].numpy(), arrays, y0, x0, c, c
            )
            arrays.update(frames=arrays["frames"].transpose(0, 3, 1, 2), tracks_xy=xy, tracks_visible=vis)
            it = dict(it, **{k: torch.from_numpy(np.ascontiguousarray(a)) for k, a in arrays.items()})
        others = np.array([t for t in range(T) if t != q])
        tg = np.sort(rng.choice(others, size=min(self.targets, others.size), replace=False))
        u8 = (it["frames"].permute(0, 2, 3, 1).numpy() * 255).round().astype(np.uint8)
        init_xy, _ = dense_init(u8, None, q, stride=self.stride, targets=list(tg))
        tg_t = torch.from_numpy(tg)
        return {
            "ref_frame": it["frames"][q],
            "ref_depth": it["depth"][q],
            "frames": it["frames"][tg_t],
            "depth": it["depth"][tg_t],
            "init_xy": torch.from_numpy(init_xy),
            "gt_xy": it["tracks_xy"][tg_t],
            "gt_vis": it["tracks_visible"][tg_t],
            "gt_depth": it["tracks_depth"][tg_t] * it["depth_scale"],
        }


def sequence_loss(
    outs: list[dict[str, torch.Tensor]],  # per iteration: xy [B,H,W,2], logd, vis_logit [B,H,W]
    gt_xy: torch.Tensor,  # [B, H, W, 2]
    gt_vis: torch.Tensor,  # [B, H, W] bool
    gt_depth: torch.Tensor,  # [B, H, W] metres in the input depth's scale (0 = unknown)
    cfg: TrainConfig,
) -> tuple[torch.Tensor, dict[str, float]]:
    """The γ-weighted sequence loss (module docstring) and its terms at the last iteration."""
    n = len(outs)
    vis = gt_vis.to(gt_xy.dtype)
    wpos = vis + cfg.occluded_weight * (1 - vis)
    dvalid = valid_depth(gt_depth)
    # Visibility is learnt for points inside the frame: the predictor marks the others occluded by rule.
    H, W = gt_xy.shape[-3:-1]
    x, y = gt_xy[..., 0], gt_xy[..., 1]
    inside = ((x >= 0) & (x < W) & (y >= 0) & (y < H)).to(gt_xy.dtype)
    logd_gt = torch.log(torch.where(dvalid, gt_depth, torch.ones_like(gt_depth)))
    total = gt_xy.new_zeros(())
    terms: dict[str, float] = {}
    for i, o in enumerate(outs):
        w = cfg.gamma ** (n - i - 1)
        err = (o["xy"] - gt_xy).abs().sum(-1).clamp(max=cfg.max_flow_error)
        l_flow = (wpos * err).sum() / wpos.sum().clamp_min(1)
        bce = F.binary_cross_entropy_with_logits(o["vis_logit"], vis, reduction="none")
        l_vis = (bce * inside).sum() / inside.sum().clamp_min(1)
        derr = (o["logd"] - logd_gt).abs().clamp(max=2.0)
        l_depth = (derr * dvalid).sum() / dvalid.sum().clamp_min(1)
        total = total + w * (l_flow + cfg.vis_weight * l_vis + cfg.depth_weight * l_depth)
        if i == n - 1:
            with torch.no_grad():
                epe = torch.linalg.norm(o["xy"] - gt_xy, dim=-1)
                terms = {
                    "flow": float(l_flow),
                    "vis": float(l_vis),
                    "depth": float(l_depth),
                    "epe_vis": float((epe * vis).sum() / vis.sum().clamp_min(1)),
                    "vis_acc": float(((o["vis_logit"] > 0) == gt_vis).float().mean()),
                }
    return total, terms


class _Step(torch.nn.Module):
    """Reference encoding + refinement in one forward, so DDP sees every parameter use."""

    def __init__(self, net: D3DPT) -> None:
        super().__init__()
        self.net = net

    def forward(self, batch: dict[str, torch.Tensor]) -> list[dict[str, torch.Tensor]]:
        n, k = batch["frames"].shape[:2]
        ref = self.net.encode_reference(batch["ref_frame"], batch["ref_depth"])
        idx = torch.arange(n, device=batch["frames"].device).repeat_interleave(k)
        return self.net(
            ref,
            idx,
            batch["frames"].flatten(0, 1),
            batch["depth"].flatten(0, 1),
            batch["init_xy"].flatten(0, 1),
            all_iters=True,
        )


_FIELDS = ["step", "loss", "flow", "vis", "depth", "epe_vis", "vis_acc", "lr", "elapsed_s"]


def _batches(ds: PairDataset, cfg: TrainConfig, start_step: int, process: int, world: int):
    """Batches from global step ``start_step`` on; epoch e visits a (seed, e) permutation of the data."""
    per_step = cfg.sequences_per_batch * world
    per_epoch = len(ds) // per_step
    if per_epoch < 1:
        raise InputError(f"{cfg.data}: {len(ds)} sequences are fewer than one batch ({per_step})")
    step = start_step
    while True:
        epoch, off = divmod(step, per_epoch)
        ds.set_epoch(epoch)
        perm = np.random.default_rng((cfg.seed, epoch)).permutation(len(ds))[: per_epoch * per_step]
        mine = perm.reshape(per_epoch, world, cfg.sequences_per_batch)[off:, process].reshape(-1)
        loader = torch.utils.data.DataLoader(
            torch.utils.data.Subset(ds, mine.tolist()),
            batch_size=cfg.sequences_per_batch,
            shuffle=False,
            num_workers=cfg.num_workers,
            persistent_workers=False,
        )
        for batch in loader:
            yield batch
            step += 1
        if step % per_epoch:  # a partial epoch can only end the run
            return


def plot_loss_curve(csv_path: str | Path, png_path: str | Path, title: str = "D3D-PT training") -> Path:
    """Sequence loss, EPE of visible points and visibility accuracy per step, as a PNG."""
    return plot_curves(
        csv_path,
        png_path,
        [
            ("loss", "sequence loss", True),
            ("epe_vis", "EPE of visible points (px)", True),
            ("vis_acc", "visibility accuracy", False),
        ],
        title,
    )


def train_tracker(cfg: TrainConfig, progress: bool = True) -> Path:
    """Train (or resume) the run ``cfg.out``; returns the run folder."""
    from accelerate import Accelerator

    accelerator = Accelerator(cpu=not torch.cuda.is_available())
    if cfg.threads and accelerator.device.type == "cpu":
        torch.set_num_threads(cfg.threads)
    out = Path(cfg.out)
    ds = PairDataset(cfg)
    # 1. Everything that can refuse the run, before anything is written to the run folder.
    saved = out / "config.json"
    doc = dataclasses.asdict(cfg)
    runtime = ("num_workers", "threads", "save_every", "log_every")  # may change between resumes
    same = {k: v for k, v in json.loads(json.dumps(doc)).items() if k not in runtime}
    try:
        old = json.loads(saved.read_text()) if saved.is_file() else None
    except (OSError, ValueError) as e:
        raise InputError(f"{saved}: not a readable run config ({type(e).__name__})") from None
    if not (old is None or isinstance(old, dict)) or (
        old is not None and {k: v for k, v in old.items() if k not in runtime} != same
    ):
        raise InputError(f"{out} holds a run with another config; use a new --out or the same options")
    torch.manual_seed(cfg.seed)
    net = D3DPT(cfg.model_config())
    opt = torch.optim.AdamW(net.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay, eps=1e-8)
    sched = torch.optim.lr_scheduler.OneCycleLR(
        opt,
        cfg.lr,
        total_steps=cfg.steps + 100,
        pct_start=cfg.pct_start,
        cycle_momentum=False,
        anneal_strategy="linear",
    )
    start, elapsed0 = load_latest_checkpoint(out, net, opt, sched, set_aside=accelerator.is_main_process)
    if start:
        logger.info("resuming %s at step %d", out, start)
    # 2. The run folder.
    if accelerator.is_main_process:
        out.mkdir(parents=True, exist_ok=True)
        saved.write_text(json.dumps(doc, indent=2) + "\n")
    step_module, opt = accelerator.prepare(_Step(net), opt)
    log_path = out / "train_log.csv"
    if accelerator.is_main_process and (start == 0 or not log_path.is_file()):
        with open(log_path, "w", newline="") as f:
            csv.DictWriter(f, _FIELDS).writeheader()
    if accelerator.is_main_process and start > 0:  # drop rows logged after the checkpoint
        with open(log_path, newline="") as f:
            rows = [r for r in csv.DictReader(f) if int(r["step"]) <= start]
        with open(log_path, "w", newline="") as f:
            w = csv.DictWriter(f, _FIELDS)
            w.writeheader()
            w.writerows(rows)

    t0 = time.perf_counter() - elapsed0
    step = start
    prog = make_progress(disable=not (progress and accelerator.is_main_process))
    with prog:
        task = prog.add_task(f"train {cfg.variant}", total=cfg.steps, completed=start)
        window: dict[str, list[float]] = {}  # per-step values since the last log row (logged as means)
        for batch in _batches(ds, cfg, start, accelerator.process_index, accelerator.num_processes):
            if step >= cfg.steps:
                break
            batch = {k: v.to(accelerator.device) for k, v in batch.items()}
            outs = step_module(batch)
            loss, terms = sequence_loss(
                outs,
                batch["gt_xy"].flatten(0, 1),
                batch["gt_vis"].flatten(0, 1),
                batch["gt_depth"].flatten(0, 1),
                cfg,
            )
            if not math.isfinite(float(loss.detach())):
                raise RuntimeError(f"non-finite loss at step {step}")
            opt.zero_grad(set_to_none=True)
            accelerator.backward(loss)
            accelerator.clip_grad_norm_(step_module.parameters(), cfg.grad_clip)
            opt.step()
            sched.step()
            step += 1
            prog.update(task, advance=1, description=f"train {cfg.variant} loss {float(loss.detach()):.3f}")
            for k, v in {"loss": float(loss.detach()), **terms}.items():
                window.setdefault(k, []).append(v)
            if accelerator.is_main_process and (step % cfg.log_every == 0 or step == cfg.steps):
                row = {k: float(np.mean(v)) for k, v in window.items()}
                row.update(step=step, lr=sched.get_last_lr()[0])
                window = {}
                row["elapsed_s"] = round(time.perf_counter() - t0, 1)
                with open(log_path, "a", newline="") as f:
                    csv.DictWriter(f, _FIELDS).writerow({k: row[k] for k in _FIELDS})
            if accelerator.is_main_process and (step % cfg.save_every == 0 or step == cfg.steps):
                save_checkpoint(
                    out, accelerator.unwrap_model(step_module).net, opt, sched, step, time.perf_counter() - t0
                )
                plot_loss_curve(log_path, out / "loss_curve.png", f"{cfg.variant} training ({cfg.data})")
    accelerator.wait_for_everyone()
    if accelerator.is_main_process:
        meta = {
            "steps": step,
            "wall_time_s": round(time.perf_counter() - t0, 1),
            "train_config": dataclasses.asdict(cfg),
        }
        save_weights(accelerator.unwrap_model(step_module).net, out / "final", meta=meta)
    return out


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--config", default="cpu-small", help=f"preset: {', '.join(PRESETS)}")
    p.add_argument("--data", help="training set folder (gsdit synth dataset; default data/gsdit-synth-train)")
    p.add_argument("--out", help="run folder (resumed when it exists)")
    p.add_argument("--variant", choices=["d3dpt", "rgbd_raft"])
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override an option")
    a = p.parse_args(argv)
    over = parse_overrides(a.set, json_values=True)
    for k in ("data", "out", "variant"):
        if getattr(a, k) is not None:
            over[k] = getattr(a, k)
    logging.basicConfig(level=logging.INFO)
    train_tracker(resolve_config(a.config, over))


if __name__ == "__main__":
    import sys

    try:
        main()
    except InputError as e:  # one line and exit 2, as the gsdit CLI does
        print(f"error: {e}", file=sys.stderr)
        sys.exit(2)
