"""Small corpora for the ``gsdit prepare`` tests: synthetic clips (9 frames, 32×48) with their depth."""

from __future__ import annotations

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
    """A randomly initialised Depth Anything (hidden size 32) with its processor, saved to ``folder``."""
    import torch
    from transformers import DepthAnythingConfig, DepthAnythingForDepthEstimation, Dinov2Config
    from transformers.models.dpt.image_processing_pil_dpt import DPTImageProcessorPil

    torch.manual_seed(0)
    backbone = Dinov2Config(
        hidden_size=32,
        num_hidden_layers=2,
        num_attention_heads=2,
        intermediate_size=64,
        patch_size=14,
        image_size=56,
        out_features=["stage1", "stage2"],
        reshape_hidden_states=False,
    )
    cfg = DepthAnythingConfig(
        backbone_config=backbone,
        reassemble_hidden_size=32,
        neck_hidden_sizes=[16, 32],
        reassemble_factors=[2, 1],
        fusion_hidden_size=16,
        head_hidden_size=8,
        patch_size=14,
    )
    model = DepthAnythingForDepthEstimation(cfg).eval()
    with torch.no_grad():  # fan-in scaled weights: the random depth varies over the image
        for p in model.parameters():
            if p.ndim > 1:
                p.normal_(0.0, 1.0 / np.sqrt(p[0].numel()))
    model.save_pretrained(folder)
    DPTImageProcessorPil(
        size={"height": 56, "width": 56}, keep_aspect_ratio=True, ensure_multiple_of=14
    ).save_pretrained(folder)
    return folder
