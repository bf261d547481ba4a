"""GS-DiT model side on tiny random CogVideoX components (gsdit.dit): widening, guidance encoding,
objective, pipeline, checkpoints, data cache, config."""

from __future__ import annotations

import copy
import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest
import torch
from paths import REPO

from gsdit.dit.checkpoint import load_gsdit_transformer, read_meta
from gsdit.dit.config import PRESETS, TrainConfig, apply_overrides, field_help, load_config, preset
from gsdit.dit.data import (
    CachedGuidanceDataset,
    cell_mask,
    inpainting_guidance,
    prepare_dataset,
    write_synthetic_pairs,
)
from gsdit.dit.guidance import encode_guidance, frames_to_tensor, guidance_frame_indices
from gsdit.dit.model import add_noise, diffusion_loss, gsdit_forward, rotary_embeddings
from gsdit.dit.pipeline import GSDiTPipeline
from gsdit.dit.tiny import COGVIDEOX_2B_SCHEDULER, TinySpec, save_tiny_base, tiny_components
from gsdit.dit.widen import GuidancePatchConv2d, GuidancePatchLinear, widen_patch_embed
from gsdit.errors import InputError
from gsdit.io.video import read_video

C = TinySpec().latent_channels

VARIANTS = {
    "sincos": TinySpec(num_layers=1),  # CogVideoX-2b style: sin-cos position tables
    "rope": TinySpec(num_layers=1, rotary=True, head_dim=16),  # CogVideoX-5b style: 3D RoPE
    "v1.5": TinySpec(num_layers=1, rotary=True, head_dim=16, patch_size_t=2),  # temporal patches, Linear proj
}


def _inputs(spec: TinySpec, seed: int = 0, b: int = 2, t: int | None = None, h: int = 8, w: int = 8):
    t = t or (2 if spec.patch_size_t else 3)
    g = torch.Generator().manual_seed(seed)
    z = torch.randn(b, t, C, h, w, generator=g)
    text = torch.randn(b, spec.max_text_len, spec.text_dim, generator=g)
    steps = torch.randint(0, 1000, (b,), generator=g)
    return z, text, steps


def _guidance(z: torch.Tensor, seed: int, scale: float = 1.0) -> torch.Tensor:
    return torch.randn(z.shape, generator=torch.Generator().manual_seed(seed)) * scale


@pytest.fixture(scope="module")
def tiny_pipe() -> GSDiTPipeline:
    parts = tiny_components(TinySpec(num_layers=1))
    widen_patch_embed(parts["transformer"], extra_channels=C)
    pipe = GSDiTPipeline(**parts)
    pipe.set_progress_bar_config(disable=True)
    return pipe


def _guidance_video(seed: int, f: int = 9, h: int = 32, w: int = 48) -> np.ndarray:
    return np.random.default_rng(seed).integers(0, 256, (f, h, w, 3), dtype=np.uint8)


# ------------------------------------------------------------------------------------------ widening
@pytest.mark.parametrize("name", list(VARIANTS))
def test_widened_model_equals_base_exactly_for_any_guidance(name):
    spec = VARIANTS[name]
    base = tiny_components(spec)["transformer"].eval()
    wide = widen_patch_embed(copy.deepcopy(base), extra_channels=C)
    assert wide.config.in_channels == 2 * C and wide.config.out_channels == C
    proj = wide.patch_embed.proj
    assert isinstance(proj, GuidancePatchLinear if spec.patch_size_t else GuidancePatchConv2d)
    z, text, t = _inputs(spec)
    rot = rotary_embeddings(base.config, z.shape[1], z.shape[3], z.shape[4])
    with torch.no_grad():
        ref = base(z, text, t, image_rotary_emb=rot, return_dict=False)[0]
        for seed, scale in [(1, 1.0), (2, 1e3), (3, 0.0)]:
            out = gsdit_forward(wide, z, _guidance(z, seed, scale), text, t, rot)
            assert torch.equal(out, ref), (name, seed)


def test_widen_rejects_bad_arguments():
    tr = tiny_components(VARIANTS["sincos"])["transformer"]
    with pytest.raises(ValueError, match="extra_channels"):
        widen_patch_embed(tr, extra_channels=0)
    widen_patch_embed(tr, extra_channels=C)
    with pytest.raises(ValueError, match="already widened"):
        widen_patch_embed(tr, extra_channels=C)


@pytest.mark.parametrize("name", ["sincos", "v1.5"])
def test_widened_transformer_round_trips_through_diffusers(tmp_path, name):
    from diffusers import CogVideoXTransformer3DModel

    spec = VARIANTS[name]
    base_dir = save_tiny_base(tmp_path / "base", spec)
    wide, meta = load_gsdit_transformer(base_dir)  # a base is widened on load
    assert (meta.base_in_channels, meta.guidance_channels) == (C, C)
    torch.nn.init.normal_(wide.patch_embed.proj.weight)  # non-zero guidance weights, as after training
    wide.save_pretrained(tmp_path / "gs" / "transformer")
    (tmp_path / "gs" / "gsdit.json").write_text(meta.to_json())

    plain = CogVideoXTransformer3DModel.from_pretrained(tmp_path / "gs", subfolder="transformer").eval()
    ours, meta2 = load_gsdit_transformer(tmp_path / "gs")
    assert plain.config.in_channels == 2 * C and meta2 == meta
    z, text, t = _inputs(spec)
    g = _guidance(z, 5)
    rot = rotary_embeddings(wide.config, z.shape[1], 8, 8)
    # a transformer-only checkpoint: the other components come from gsdit.json's base_model
    pipe = GSDiTPipeline.from_pretrained(tmp_path / "gs")
    assert pipe.gsdit_meta.base_model == str(base_dir)
    with torch.no_grad():
        ref = gsdit_forward(wide.eval(), z, g, text, t, rot)
        assert torch.equal(gsdit_forward(ours.eval(), z, g, text, t, rot), ref)
        assert torch.equal(gsdit_forward(pipe.transformer.eval(), z, g, text, t, rot), ref)
        # diffusers' fused projection: same function up to float rounding
        torch.testing.assert_close(gsdit_forward(plain, z, g, text, t, rot), ref, rtol=1e-5, atol=1e-5)


def test_one_optimisation_step_makes_the_guidance_matter():
    spec = VARIANTS["sincos"]
    tr = widen_patch_embed(tiny_components(spec)["transformer"], extra_channels=C)
    sched = tiny_components(spec)["scheduler"]
    z, text, t = _inputs(spec)
    g1, g2 = _guidance(z, 1), _guidance(z, 2)
    with torch.no_grad():
        assert torch.equal(gsdit_forward(tr, z, g1, text, t), gsdit_forward(tr, z, g2, text, t))
    opt = torch.optim.AdamW(tr.parameters(), lr=1e-3)
    x0 = z
    noise = torch.randn(z.shape, generator=torch.Generator().manual_seed(9))
    a = sched.alphas_cumprod[t]
    zt = add_noise(x0, noise, a)
    loss = diffusion_loss(gsdit_forward(tr, zt, g1, text, t), x0, noise, zt, a, "v_prediction").mean()
    loss.backward()
    assert tr.patch_embed.proj.weight.grad[:, C:].abs().sum() > 0  # the zero weights receive gradient
    opt.step()
    with torch.no_grad():
        d = (gsdit_forward(tr, z, g1, text, t) - gsdit_forward(tr, z, g2, text, t)).abs().max()
    assert d > 1e-4


def test_overfitting_one_tiny_batch_lowers_the_loss_tenfold():
    spec = VARIANTS["sincos"]
    parts = tiny_components(spec, seed=1)
    tr = widen_patch_embed(parts["transformer"], extra_channels=C).train()
    sched = parts["scheduler"]
    g = torch.Generator().manual_seed(0)
    x0 = torch.randn(2, 3, C, 8, 8, generator=g) * 0.5
    guide = x0 + 0.1 * torch.randn(x0.shape, generator=g)  # guidance carries the answer
    text = torch.randn(2, spec.max_text_len, spec.text_dim, generator=g)
    noise = torch.randn(x0.shape, generator=g)
    t = torch.tensor([300, 700])
    a = sched.alphas_cumprod[t]
    zt = add_noise(x0, noise, a)
    opt = torch.optim.Adam(tr.parameters(), lr=3e-3)
    losses = []
    for _ in range(80):  # ~60x lower by step 80 at this learning rate
        loss = diffusion_loss(gsdit_forward(tr, zt, guide, text, t), x0, noise, zt, a, "v_prediction").mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
        losses.append(loss.item())
    assert losses[-1] < losses[0] / 10, (losses[0], losses[-1])


def test_v_objective_equals_v_mse_and_epsilon_form():
    g = torch.Generator().manual_seed(0)
    x0, eps, pred = (torch.randn(3, 2, 4, generator=g) for _ in range(3))
    a = torch.tensor([0.9, 0.5, 0.1])
    zt = add_noise(x0, eps, a)
    v = a.sqrt()[:, None, None] * eps - (1 - a).sqrt()[:, None, None] * x0
    torch.testing.assert_close(
        diffusion_loss(pred, x0, eps, zt, a, "v_prediction"), ((pred - v) ** 2).mean((1, 2))
    )
    torch.testing.assert_close(
        diffusion_loss(pred, x0, eps, zt, a, "epsilon"), ((pred - eps) ** 2).mean((1, 2))
    )
    with pytest.raises(ValueError, match="prediction_type"):
        diffusion_loss(pred, x0, eps, zt, a, "flow")


# ------------------------------------------------------------------------------------------ guidance
def test_single_frame_encoding_equals_three_copies_in_front(tiny_pipe):
    """The causal VAE's own first-frame padding makes E([f]) = E([f, f, f, f]) (guidance.py docstring)."""
    vae = tiny_pipe.vae
    f = torch.rand(2, 3, 1, 32, 48, generator=torch.Generator().manual_seed(0)) * 2 - 1
    with torch.no_grad():
        single = vae.encode(f).latent_dist.mode()
        copies = vae.encode(f.repeat(1, 1, 4, 1, 1)).latent_dist.mode()
    assert single.shape == copies.shape == (2, C, 1, 4, 6)
    torch.testing.assert_close(single, copies, rtol=0, atol=1e-5)
    # encode_guidance = the scaled posterior mode of each frame alone; "pad3-black" differs
    frames = f[:, :, 0][None]  # [1, 2, 3, H, W]: two guidance frames of one video
    lat = encode_guidance(vae, frames)
    torch.testing.assert_close(lat[0], single[:, :, 0] * vae.config.scaling_factor)
    black = encode_guidance(vae, frames, encoding="pad3-black")
    assert (black - lat).abs().max() > 1e-2


def test_guidance_chunks_stay_below_the_safe_convolution_split():
    """13 guidance frames of CogVideoX's VAE at 480x720 in one call would make CogVideoXSafeConv3d split
    1-frame clips along time (and raise): the default chunk keeps every encoder input below 2 GiB."""
    from types import SimpleNamespace

    from gsdit.dit.guidance import safe_chunk

    vae = SimpleNamespace(config=SimpleNamespace(block_out_channels=(128, 256, 256, 512)))
    n = safe_chunk(vae, 480, 720)
    # widest input: block 0's 128 channels at full size over 1 + 2 (causal padding) frames
    elements = lambda k: k * 128 * 3 * 480 * 720  # noqa: E731
    assert elements(n) * 2 / 1024**3 <= 2.0 < elements(n + 1) * 2 / 1024**3
    assert n < 13 and safe_chunk(vae, 60, 90) >= 13 and safe_chunk(vae, 10_000, 10_000) == 1


def test_guidance_encoding_is_slicing_tiling_and_chunk_aware(tiny_pipe):
    vae = tiny_pipe.vae
    frames = torch.rand(2, 3, 3, 64, 64, generator=torch.Generator().manual_seed(1)) * 2 - 1
    ref = encode_guidance(vae, frames)
    assert ref.shape == (2, 3, C, 8, 8)
    torch.testing.assert_close(encode_guidance(vae, frames, chunk_frames=2), ref, rtol=1e-4, atol=1e-5)
    vae.enable_slicing()
    try:
        torch.testing.assert_close(encode_guidance(vae, frames), ref, rtol=1e-4, atol=1e-5)
    finally:
        vae.disable_slicing()
    vae.enable_tiling(tile_sample_min_height=48, tile_sample_min_width=48)
    try:
        tiled = encode_guidance(vae, frames)  # tiles blend at seams: close, not equal
        assert tiled.shape == ref.shape and torch.isfinite(tiled).all()
    finally:
        vae.disable_tiling()


def test_guidance_frame_selection_and_frame_conversion():
    assert (
        guidance_frame_indices(49).tolist() == list(range(0, 49, 4)) and len(guidance_frame_indices(49)) == 13
    )
    with pytest.raises(ValueError, match="4k\\+1"):
        guidance_frame_indices(48)
    x = frames_to_tensor(np.array([[[[0, 255, 51]]]], dtype=np.uint8))
    torch.testing.assert_close(x.flatten(), torch.tensor([-1.0, 1.0, -0.6]))
    with pytest.raises(ValueError, match="\\[0, 1\\]"):
        frames_to_tensor(np.full((1, 2, 2, 3), 2.0, np.float32))


# ------------------------------------------------------------------------------------------ pipeline
def test_pipeline_runs_end_to_end(tiny_pipe):
    video = _guidance_video(0)
    out = tiny_pipe(
        video, prompt="a cat walks", num_inference_steps=2, generator=torch.Generator().manual_seed(0)
    )
    frames = out.frames
    assert frames.shape == (1, 9, 32, 48, 3) and frames.dtype == np.float32
    assert np.isfinite(frames).all() and frames.min() >= 0 and frames.max() <= 1
    lat = tiny_pipe([video, video], num_inference_steps=1, output_type="latent", guidance_scale=1.0).frames
    assert lat.shape == (2, 3, C, 4, 6)


def test_pipeline_with_temporal_patches_keeps_the_frame_count():
    """CogVideoX 1.5 (p_t = 2): 9 frames -> 3 latent frames, padded to 4 for the transformer, 9 frames out.
    Also runs CogVideoX-5b's DPM scheduler (its two-estimate step)."""
    from diffusers import CogVideoXDPMScheduler

    parts = tiny_components(VARIANTS["v1.5"])
    parts["scheduler"] = CogVideoXDPMScheduler(**COGVIDEOX_2B_SCHEDULER)
    widen_patch_embed(parts["transformer"], extra_channels=C)
    pipe = GSDiTPipeline(**parts)
    pipe.set_progress_bar_config(disable=True)
    frames = pipe(
        _guidance_video(0), num_inference_steps=3, generator=torch.Generator().manual_seed(0)
    ).frames
    assert frames.shape == (1, 9, 32, 48, 3) and np.isfinite(frames).all()


def test_zero_initialised_pipeline_ignores_the_guidance(tiny_pipe):
    """Before training the widened model is the base model: the render cannot change the output."""
    kw = dict(prompt="a dog", num_inference_steps=2, output_type="latent")
    a = tiny_pipe(_guidance_video(1), generator=torch.Generator().manual_seed(3), **kw).frames
    b = tiny_pipe(_guidance_video(2), generator=torch.Generator().manual_seed(3), **kw).frames
    assert torch.equal(a, b)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(guidance_video=np.zeros((13, 32, 32, 3), np.uint8)), "8k\\+1"),
        (dict(guidance_video=np.zeros((9, 40, 32, 3), np.uint8)), "multiples of 16"),
        (
            dict(
                guidance_video=np.zeros((9, 32, 32, 3), np.uint8),
                prompt="x",
                prompt_embeds=torch.zeros(1, 16, 32),
            ),
            "not both",
        ),
        (dict(guidance_video=np.zeros((9, 32, 32, 3), np.uint8), prompt=["a", "b"]), "2 prompts for 1"),
        (dict(guidance_video="video.mp4"), "guidance_video must be"),
        (dict(guidance_video=np.zeros((9, 32, 32, 3), np.uint8), output_type="gif"), "output_type"),
    ],
)
def test_pipeline_rejects_bad_inputs(tiny_pipe, kwargs, match):
    with pytest.raises(ValueError, match=match):
        tiny_pipe(num_inference_steps=1, **kwargs)


def test_pipeline_save_load_gives_identical_outputs(tmp_path, tiny_pipe):
    with torch.no_grad():  # a trained-looking model: non-zero guidance weights
        tiny_pipe.transformer.patch_embed.proj.weight[:, C:].normal_(
            0, 0.1, generator=torch.Generator().manual_seed(0)
        )
    try:
        video = _guidance_video(4)
        kw = dict(prompt="a red car", num_inference_steps=2)
        ref = tiny_pipe(video, generator=torch.Generator().manual_seed(1), **kw).frames
        tiny_pipe.save_pretrained(tmp_path / "gs")
        meta = read_meta(tmp_path / "gs")
        assert meta is not None and meta.guidance_channels == C and meta.guidance_encoding == "single"
        index = json.loads((tmp_path / "gs" / "model_index.json").read_text())
        assert (
            index["_class_name"] == "GSDiTPipeline"
            and index["transformer"][1] == "CogVideoXTransformer3DModel"
        )
        loaded = GSDiTPipeline.from_pretrained(tmp_path / "gs")
        loaded.set_progress_bar_config(disable=True)
        assert np.array_equal(loaded(video, generator=torch.Generator().manual_seed(1), **kw).frames, ref)
    finally:
        with torch.no_grad():
            tiny_pipe.transformer.patch_embed.proj.weight[:, C:].zero_()


def test_from_pretrained_widens_a_cogvideox_base(tmp_path):
    from diffusers import CogVideoXTransformer3DModel

    base_dir = save_tiny_base(tmp_path / "base", VARIANTS["rope"])
    pipe = GSDiTPipeline.from_pretrained(base_dir)
    assert pipe.transformer.config.in_channels == 2 * C
    assert pipe.gsdit_meta.base_model == str(base_dir) and pipe.gsdit_meta.base_in_channels == C
    base = CogVideoXTransformer3DModel.from_pretrained(base_dir, subfolder="transformer").eval()
    z, text, t = _inputs(VARIANTS["rope"])
    rot = rotary_embeddings(base.config, 3, 8, 8)
    with torch.no_grad():
        ref = base(z, text, t, image_rotary_emb=rot, return_dict=False)[0]
        assert torch.equal(gsdit_forward(pipe.transformer.eval(), z, _guidance(z, 1), text, t, rot), ref)
    pipe.set_progress_bar_config(disable=True)
    assert pipe(_guidance_video(0), num_inference_steps=1).frames.shape == (1, 9, 32, 48, 3)


def test_pipeline_requires_a_widened_transformer():
    parts = tiny_components(VARIANTS["sincos"])
    with pytest.raises(ValueError, match="widen_patch_embed"):
        GSDiTPipeline(**parts)


# ------------------------------------------------------------------------------------------ data
def test_dispersed_and_grid_masks_follow_their_definition():
    rng = np.random.default_rng(0)
    m = cell_mask(80, 80, 16, 0.4, rng)  # 25 cells of 16 px
    assert m.mean() == pytest.approx(0.4)
    cells = m.reshape(5, 16, 5, 16)
    assert (cells == cells[:, :1, :, :1]).all()  # constant within each cell
    g = cell_mask(320, 512, 256, 0.4, np.random.default_rng(1), random_offset=True)
    # the masked set is a union of whole cells of a shifted 256-px grid: rows/cols change only at grid lines
    row_change = np.nonzero(np.any(g[1:] != g[:-1], axis=1))[0] + 1
    col_change = np.nonzero(np.any(g[:, 1:] != g[:, :-1], axis=0))[0] + 1
    assert len(set(row_change % 256)) <= 1 and len(set(col_change % 256)) <= 1
    frames = np.full((3, 80, 80, 3), 200, np.uint8)
    a = inpainting_guidance(frames, "inpaint-a", "clip", seed=0, mask_cell=16)
    assert np.array_equal(a, inpainting_guidance(frames, "inpaint-a", "clip", seed=0, mask_cell=16))
    assert [(f == 0).all(-1).mean() for f in a] == pytest.approx([0.4] * 3)
    assert not np.array_equal(a[0], a[1])  # independent per frame
    with pytest.raises(InputError, match="inpaint"):
        inpainting_guidance(frames, "inpaint-c", "clip")


@pytest.fixture(scope="module")
def tiny_base(tmp_path_factory) -> Path:
    return save_tiny_base(tmp_path_factory.mktemp("dit") / "base", TinySpec(num_layers=1))


def test_prepare_dataset_caches_what_the_pipeline_would_encode(tmp_path, tiny_base):
    pairs = write_synthetic_pairs(tmp_path / "pairs", n=2, height=32, width=48, num_frames=9, seed=0)
    cache = prepare_dataset(pairs, tmp_path / "cache", tiny_base, num_frames=9)
    ds = CachedGuidanceDataset(cache)
    assert len(ds) == 2 and ds.manifest["latent_frames"] == 3
    item = ds[0]
    assert item["posterior"].shape == (3, 2 * C, 4, 6) and item["guidance"].shape == (3, C, 4, 6)
    assert item["prompt_embeds"].shape == (16, 32) and ds.empty_prompt_embeds.shape == (16, 32)
    # the cached guidance is exactly the pipeline's encoding of the decoded guidance video

    pipe = GSDiTPipeline.from_pretrained(tiny_base)
    guide, _ = read_video(pairs / "clip000" / "guidance.mp4")
    torch.testing.assert_close(item["guidance"], pipe.encode_guidance(frames_to_tensor(guide)[None])[0])
    # reused when unchanged, refused when the settings differ
    assert prepare_dataset(pairs, tmp_path / "cache", tiny_base, num_frames=9) == cache
    with pytest.raises(InputError, match="other settings"):
        prepare_dataset(pairs, tmp_path / "cache", tiny_base, num_frames=5)
    inp = prepare_dataset(
        pairs, tmp_path / "inp", tiny_base, num_frames=5, guidance_source="inpaint-b", height=32, width=32
    )
    assert CachedGuidanceDataset(inp)[1]["guidance"].shape == (2, C, 4, 4)


def test_prepare_dataset_reports_bad_samples(tmp_path, tiny_base):
    pairs = write_synthetic_pairs(tmp_path / "pairs", n=2, height=32, width=32, num_frames=9, seed=0)
    with pytest.raises(InputError, match="need 13"):
        prepare_dataset(pairs, tmp_path / "c1", tiny_base, num_frames=13)
    (pairs / "clip001" / "caption.txt").unlink()
    with pytest.raises(InputError, match="clip001 lacks caption.txt"):
        prepare_dataset(pairs, tmp_path / "c2", tiny_base, num_frames=9)
    assert not (tmp_path / "c2").exists()
    with pytest.raises(InputError, match="not a directory"):
        prepare_dataset(tmp_path / "nothing", tmp_path / "c3", tiny_base)


# ------------------------------------------------------------------------------------------ config
def test_presets_overrides_and_shipped_config_files():
    paper = preset("paper")
    assert (paper.height, paper.width, paper.num_frames, paper.learning_rate, paper.max_train_steps) == (
        320,
        512,
        49,
        3e-5,
        100_000,
    )
    assert paper.base_model == "THUDM/CogVideoX-2b" and paper.mixed_precision == "bf16"
    for name in PRESETS:
        assert load_config(REPO / "configs" / "dit" / f"{name}.yaml") == preset(name)
    cfg = apply_overrides(
        paper, {"learning_rate": "1e-4", "ema": "true", "run_name": "none", "max_train_steps": "2e3"}
    )
    assert (cfg.learning_rate, cfg.ema, cfg.run_name, cfg.max_train_steps) == (1e-4, True, None, 2000)
    with pytest.raises(InputError, match="unknown config field"):
        apply_overrides(paper, {"lr": 1})
    with pytest.raises(InputError, match="cannot read"):
        apply_overrides(paper, {"max_train_steps": "many"})
    with pytest.raises(InputError, match="num_frames"):
        load_config("paper", {"num_frames": 45})
    with pytest.raises(InputError, match="neither a preset"):
        load_config("no-such-preset")
    helps = field_help()
    assert set(helps) == {f.name for f in dataclasses.fields(TrainConfig)} and all(helps.values())


@pytest.mark.parametrize("fast", [False, True])
def test_bfloat16_on_a_cpu_without_native_bfloat16_warns(tmp_path, monkeypatch, caplog, fast):
    """--dtype bfloat16 on an AVX2-only CPU runs oneDNN's emulated bfloat16 (tens of times slower): one
    warning says so; a CPU with native bfloat16 gets none."""
    import logging

    from gsdit.dit import generate as gen
    from gsdit.dit.tiny import save_tiny_gsdit

    d = save_tiny_gsdit(tmp_path / "dit")
    monkeypatch.setattr(gen, "cpu_bf16_fast", lambda: fast)
    with caplog.at_level(logging.WARNING, logger="gsdit.dit.generate"):
        pipe = gen.load_pipeline(str(d), device="cpu", dtype="bfloat16")
    assert pipe.transformer.dtype == torch.bfloat16
    warned = [r for r in caplog.records if "emulated" in r.getMessage()]
    assert len(warned) == (0 if fast else 1)
