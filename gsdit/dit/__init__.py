"""GS-DiT: CogVideoX conditioned on renders of a pseudo 4D Gaussian field (GS-DiT §3.3).

Submodules: :mod:`~gsdit.dit.widen` (patch-embedding widening), :mod:`~gsdit.dit.guidance` (guidance
frames → latents), :mod:`~gsdit.dit.model` (denoiser call, objective), :mod:`~gsdit.dit.pipeline`
(``GSDiTPipeline``), :mod:`~gsdit.dit.checkpoint` (the checkpoint format), :mod:`~gsdit.dit.data` (dataset and
cache), :mod:`~gsdit.dit.pairs`, :mod:`~gsdit.dit.pair_options` and :mod:`~gsdit.dit.pair_files` (training
pairs), :mod:`~gsdit.dit.config`, :mod:`~gsdit.dit.train`,
:mod:`~gsdit.dit.train_state`, :mod:`~gsdit.dit.train_data` and :mod:`~gsdit.dit.train_export` (training),
:mod:`~gsdit.dit.generate` (inference entry point), :mod:`~gsdit.dit.long` (clips longer than one window),
:mod:`~gsdit.dit.checks` (up-front input checks), :mod:`~gsdit.dit.tiny` (tiny random components),
:mod:`~gsdit.dit.memory_configs`, :mod:`~gsdit.dit.memory`, :mod:`~gsdit.dit.memory_trace`,
:mod:`~gsdit.dit.memory_estimate` and :mod:`~gsdit.dit.memory_report` (parameter counts and peak-memory
estimates of the CogVideoX bases); :mod:`~gsdit.dit.train_vae`, :mod:`~gsdit.dit.vae_data` and
:mod:`~gsdit.dit.vae_model` (training the small VAE as an autoencoder). See README.md beside this file.

The names below are imported lazily, so ``import gsdit.dit`` does not import diffusers.
"""

from __future__ import annotations

import importlib

__all__ = [
    "widen_patch_embed",
    "GSDiTPipeline",
    "GSDiTPipelineOutput",
    "GSDiTMeta",
    "load_gsdit_transformer",
    "encode_guidance",
    "TrainConfig",
    "load_config",
    "train_dit",
    "prepare_dataset",
    "generate_from_guidance",
    "generate_videos",
    "generate_video",
    "plan_windows",
    "load_pipeline",
]

_WHERE = {
    "widen_patch_embed": "widen",
    "GSDiTPipeline": "pipeline",
    "GSDiTPipelineOutput": "pipeline",
    "GSDiTMeta": "checkpoint",
    "load_gsdit_transformer": "checkpoint",
    "encode_guidance": "guidance",
    "TrainConfig": "config",
    "load_config": "config",
    "train_dit": "train",
    "prepare_dataset": "data",
    "generate_from_guidance": "generate",
    "generate_videos": "generate",
    "generate_video": "long",
    "plan_windows": "long",
    "load_pipeline": "generate",
}


def __getattr__(name: str):
    if name in _WHERE:
        return getattr(importlib.import_module(f"gsdit.dit.{_WHERE[name]}"), name)
    raise AttributeError(f"module 'gsdit.dit' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(__all__)
