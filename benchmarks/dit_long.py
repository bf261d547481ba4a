"""Long-video seams: `gsdit generate` on a 97-frame clip in overlapping windows, seam ratios per mode.

    python benchmarks/dit_long.py --dit weights/<model>            # a trained GS-DiT: the acceptance numbers
    python benchmarks/dit_long.py                                  # tiny random pipeline: shows it runs only
    python benchmarks/dit_long.py --dit D --clip my.mp4 --depth my_depth.npz --size 320x512

The clip (default: synthetic scene 0 from gsdit.synth, 97 frames at the model's native size, exact depth) is
re-shot along one camera (``--trajectory``, default ``arcball:left``) by the same code as ``gsdit generate``
(:func:`gsdit.pipeline.generate.generate`): one field, the guidance rendered once, GS-DiT in windows of
``--window`` frames overlapping by ``--overlap`` (defaults: the model's). Each ``--modes`` entry runs once;
its ``summary.json`` seam report (:func:`gsdit.eval.seams.seam_report`: per seam, the largest frame-to-frame
mean absolute difference over the pairs touching the shared frames, divided by the median difference inside
the windows) goes into ``benchmarks/results/dit_long.{json,md}``. The acceptance bar is ratio ≤ 1.5 at
every seam. Without ``--dit`` a tiny random pipeline is made and the results are labelled as meaningless
(its frames are noise).
"""

from __future__ import annotations

import argparse
import json
import logging
import shlex
import sys
import tempfile
import time
from pathlib import Path

try:
    import gsdit  # noqa: F401
except ImportError:  # running from a checkout without `pip install -e .`
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np

from gsdit.io.video import write_video

REPO = Path(__file__).resolve().parents[1]
RESULTS = REPO / "benchmarks" / "results"
BAR = 1.5
TINY_LABEL = (
    "TINY RANDOM PIPELINE (untrained random weights of gsdit.dit.tiny): its frames are noise, so these "
    "ratios only show that the script runs; they say nothing about seam quality and pass/fail is not judged"
)
log = logging.getLogger("dit_long")


def native_size(dit: Path) -> tuple[int, int]:
    """(height, width) the transformer was made for: sample_height/width latents × the VAE's ×8."""
    try:
        tr = json.loads((dit / "transformer" / "config.json").read_text())
        vae = json.loads((dit / "vae" / "config.json").read_text())
    except (OSError, ValueError):
        raise SystemExit(f"{dit}: cannot read transformer/ and vae/ config.json; pass --size HxW") from None
    scale = 2 ** (len(vae["block_out_channels"]) - 1)
    return tr["sample_height"] * scale, tr["sample_width"] * scale


def synthetic_clip(folder: Path, frames: int, height: int, width: int, seed: int) -> tuple[Path, Path]:
    """Scene ``seed`` of gsdit.synth as a user's files: clip.mp4 (crf 12) and depth.npy (metres)."""
    from gsdit.synth import make_scene, render_scene

    r = render_scene(make_scene(seed=seed, num_frames=frames, height=height, width=width))
    write_video(folder / "clip.mp4", r.rgb, fps=8, crf=12)
    np.save(folder / "depth.npy", r.depth)
    return folder / "clip.mp4", folder / "depth.npy"


def run_mode(args, clip: Path, depth: Path | None, dit: Path, mode: str, out: Path, judge: bool) -> dict:
    """One `gsdit generate` run; its summary's generate entry with the wall time (``passes``: None unless
    ``judge``)."""
    from gsdit.pipeline.generate import generate
    from gsdit.pipeline.options import (
        CameraOptions,
        ClipOptions,
        DepthOptions,
        EditOptions,
        FieldOptions,
        GenerateOptions,
        OutputOptions,
    )

    size = f"{args.size[0]}x{args.size[1]}"
    gen = GenerateOptions(
        dit=str(dit),
        prompt=args.prompt,
        steps=args.steps,
        guidance_scale=args.guidance_scale,
        seed=args.seed,
        device=args.device,
        window=args.window,
        overlap=args.overlap,
        long_mode=mode,
    )
    t0 = time.perf_counter()
    generate(
        ClipOptions(video=clip, frames=args.frames, size=size),
        DepthOptions(depth=None if depth is None else str(depth)),
        FieldOptions(),
        EditOptions(),
        CameraOptions(trajectory=[args.trajectory]),
        OutputOptions(out=out),
        gen,
    )
    seconds = time.perf_counter() - t0
    summary = json.loads((out / "summary.json").read_text())
    g = summary["generate"]
    (cam,) = g["cameras"]
    seams = cam["seams"]
    return {
        "seconds": round(seconds, 2),
        "window": g["window"],
        "overlap": g["overlap"],
        "frames": cam["frames"],
        "padded_frames": cam["padded_frames"],
        "windows": cam["windows"],
        "within_median": seams["within_median"],
        "max_ratio": seams["max_ratio"],
        "phase_medians": seams["phase_medians"],
        "max_phase_ratio": seams["max_phase_ratio"],
        "single_window_ratio": seams["within_max_ratio"],
        "passes": (seams["max_ratio"] is not None and seams["max_ratio"] <= BAR) if judge else None,
        "seams": [
            {
                k: s[k]
                for k in (
                    "windows",
                    "frames",
                    "pairs",
                    "max_difference",
                    "ratio",
                    "mean_ratio",
                    "phase_ratio",
                )
            }
            for s in seams["seams"]
        ],
    }


def write_markdown(doc: dict, path: Path) -> None:
    lines = [
        "# Long-video seams (`benchmarks/dit_long.py`)",
        "",
        f"**{doc['label']}**",
        "",
        f"Command: `{doc['command']}`  ",
        f"Model: `{doc['dit']}`; clip: {doc['clip']}; camera `{doc['trajectory']}`; {doc['steps']} steps, "
        f"seed {doc['seed']}; {doc['device']}.",
        "",
        "Seam ratio = the largest frame-to-frame mean absolute difference over the pairs touching the frames "
        "two windows share, over the median difference inside the windows (bar: ≤ 1.5 at every seam). "
        "Phase-matched ratio = the same with each pair compared with the inside-window pairs at the same "
        "position in the VAE's 4-frame latent rhythm (gsdit.eval.seams). Inside max = the largest "
        "inside-window difference over the same median: what the plain measure reads where there is no seam.",
        "",
        "| mode | window / overlap | windows | within-window median (levels) | seam ratios | max | ≤ 1.5 | "
        "inside max | phase-matched ratios | max | seconds |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for mode, r in doc["modes"].items():
        ratios = ", ".join("n/a" if s["ratio"] is None else f"{s['ratio']:.2f}" for s in r["seams"])
        med = "n/a" if r["within_median"] is None else f"{r['within_median']:.2f}"
        mx = "n/a" if r["max_ratio"] is None else f"{r['max_ratio']:.2f}"
        wins = " ".join(f"[{s},{e})" for s, e in r["windows"])
        ok = "not judged" if r["passes"] is None else "yes" if r["passes"] else "no"
        fmt = lambda v: "n/a" if v is None else f"{v:.2f}"  # noqa: E731
        phase = ", ".join(fmt(s.get("phase_ratio")) for s in r["seams"])
        lines.append(
            f"| {mode} | {r['window']} / {r['overlap']} | {wins} | {med} | {ratios} | {mx} | {ok} | "
            f"{fmt(r.get('single_window_ratio'))} | {phase} | {fmt(r.get('max_phase_ratio'))} | "
            f"{r['seconds']:.1f} |"
        )
    path.write_text("\n".join(lines) + "\n")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--dit", type=Path, help="GS-DiT checkpoint folder (default: a tiny random one)")
    parser.add_argument("--clip", type=Path, help="video file or frame folder (default: synthetic scene)")
    parser.add_argument("--depth", type=Path, help="depth of --clip (npy/npz/PNG folder or a depth model)")
    parser.add_argument("--scene-seed", type=int, default=0, help="seed of the default synthetic scene")
    parser.add_argument("--frames", type=int, default=97, help="frames of the clip to generate")
    parser.add_argument("--size", help="HEIGHTxWIDTH (default: the model's native size)")
    parser.add_argument("--trajectory", default="arcball:left", help="the new camera")
    parser.add_argument("--window", type=int, help="frames per window (default: the model's native count)")
    parser.add_argument("--overlap", type=int, help="least overlap in frames, 4m+1 (default: the model's)")
    parser.add_argument("--modes", default="condition,blend", help="comma-separated long modes")
    parser.add_argument("--steps", type=int, default=50, help="denoising steps")
    parser.add_argument("--guidance-scale", type=float, default=6.0)
    parser.add_argument("--prompt", default="")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--device", default=None)
    parser.add_argument("--label", help="what the numbers are (default: from --dit)")
    parser.add_argument("--out", type=Path, default=RESULTS / "dit_long", help="results stem (.json, .md)")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(name)s: %(message)s")
    modes = [m.strip() for m in args.modes.split(",") if m.strip()]

    with tempfile.TemporaryDirectory(prefix="dit_long_") as tmp_s:
        tmp = Path(tmp_s)
        if args.dit is None:
            from gsdit.dit.tiny import TinySpec, save_tiny_gsdit

            dit = save_tiny_gsdit(
                tmp / "tiny_dit", TinySpec(sample_height=8, sample_width=12, sample_frames=17)
            )
            label = args.label or TINY_LABEL
        else:
            dit = args.dit
            label = args.label or f"GS-DiT checkpoint {args.dit}"
        from gsdit.pipeline.sizes import parse_size

        args.size = parse_size(args.size) if args.size else native_size(Path(dit))
        if args.clip is None:
            clip, depth = synthetic_clip(tmp, args.frames, *args.size, seed=args.scene_seed)
            clip_desc = f"synthetic scene {args.scene_seed} (gsdit.synth), {args.frames} frames"
        else:
            clip, depth = args.clip, args.depth
            clip_desc = f"{args.clip}, first {args.frames} frames"
        clip_desc += f", {args.size[0]}x{args.size[1]}"
        results = {}
        for mode in modes:
            log.info("mode %s", mode)
            results[mode] = run_mode(
                args, clip, depth, Path(dit), mode, tmp / f"out_{mode}", args.dit is not None
            )
            log.info("mode %s: max seam ratio %s", mode, results[mode]["max_ratio"])
    import torch

    doc = {
        "label": label,
        "command": "python benchmarks/dit_long.py "
        + " ".join(shlex.quote(a) for a in (argv or sys.argv[1:])),
        "dit": "tiny random (made by the script)" if args.dit is None else str(args.dit),
        "clip": clip_desc,
        "trajectory": args.trajectory,
        "steps": args.steps,
        "guidance_scale": args.guidance_scale,
        "seed": args.seed,
        "bar": BAR,
        "device": args.device or ("cuda" if torch.cuda.is_available() else "cpu"),
        "modes": results,
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.with_suffix(".json").write_text(json.dumps(doc, indent=2) + "\n")
    write_markdown(doc, args.out.with_suffix(".md"))
    log.info("wrote %s.{json,md}", args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
