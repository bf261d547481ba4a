"""Small corpora for the ``gsdit prepare`` tests: synthetic clips (9 frames, 32×48) with their depth."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from gsdit.io.video import write_video
from gsdit.synth import make_scene, render_scene

FRAMES, H, W = 9, 32, 48
ARGS = ["--frames", str(FRAMES), "--size", f"{H}x{W}", "--no-progress"]


def synthetic_clip(folder: Path, seed: int, caption: str = "") -> np.ndarray:
    """``folder/video.mp4`` + ``depth.npy`` (+ ``caption.txt``) of a synthetic scene; returns its frames."""
    r = render_scene(make_scene(seed=seed, num_frames=FRAMES, height=H, width=W))
    folder.mkdir(parents=True, exist_ok=True)
    write_video(folder / "video.mp4", r.rgb, fps=8, crf=12)
    np.save(folder / "depth.npy", r.depth)
    if caption:
        (folder / "caption.txt").write_text(caption + "\n")
    return r.rgb


def seven_clips(root: Path) -> list[str]:
    """5 synthetic clips, one corrupt mp4 (``corrupt``), one with depth of the wrong shape (``bad-depth``);
    returns the names of the 5 good ones."""
    good = [f"synth{i}" for i in range(5)]
    for i, name in enumerate(good):
        synthetic_clip(root / name, 300 + i, caption=f"synthetic scene {i}")
    synthetic_clip(root / "bad-depth", 310)
    np.save(root / "bad-depth" / "depth.npy", np.ones((FRAMES, 40, 40), np.float32))
    (root / "corrupt").mkdir()
    data = (root / "synth0" / "video.mp4").read_bytes()
    (root / "corrupt" / "video.mp4").write_bytes(
        data[:48] + bytes(len(data) - 48)
    )  # header kept, rest zeroed
    np.save(root / "corrupt" / "depth.npy", np.ones((FRAMES, H, W), np.float32))
    return good


def tiny_depth_model(folder: Path) -> Path:
    """A randomly initialised Depth Anything with its processor, saved to ``folder`` (tests/depth's)."""
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "depth"))
    from test_depth import tiny_depth_anything

    return tiny_depth_anything(folder)
