"""Long videos (gsdit.dit.long): the window schedule, the cross-fade, latent-prefix conditioning and the
single-window equivalence, on tiny random CogVideoX components (their output is noise: behaviour only)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from gsdit.dit.generate import generate_from_guidance
from gsdit.dit.guidance import frames_to_tensor
from gsdit.dit.long import (
    check_long_options,
    composite_window,
    crossfade_weights,
    default_overlap,
    generate_video,
    native_window,
    plan_windows,
    resolve_long_options,
)
from gsdit.dit.pipeline import GSDiTPipeline
from gsdit.dit.tiny import COGVIDEOX_2B_SCHEDULER, TinySpec, tiny_components
from gsdit.dit.widen import widen_patch_embed
from gsdit.errors import InputError

C = TinySpec().latent_channels
STEPS = 3


def _pipe(spec: TinySpec, dpm: bool = False) -> GSDiTPipeline:
    parts = tiny_components(spec)
    if dpm:
        from diffusers import CogVideoXDPMScheduler

        parts["scheduler"] = CogVideoXDPMScheduler(**COGVIDEOX_2B_SCHEDULER)
    widen_patch_embed(parts["transformer"], extra_channels=C)
    with torch.no_grad():  # a trained-looking model: the guidance matters
        parts["transformer"].patch_embed.proj.weight[:, C:].normal_(
            0, 0.1, generator=torch.Generator().manual_seed(0)
        )
    pipe = GSDiTPipeline(**parts)
    pipe.set_progress_bar_config(disable=True)
    return pipe


@pytest.fixture(scope="module")
def pipe() -> GSDiTPipeline:
    """Native window 9 frames (the tiny transformer's sample_frames)."""
    return _pipe(TinySpec(num_layers=1))


def _video(n: int, seed: int = 0, h: int = 32, w: int = 32) -> np.ndarray:
    return np.random.default_rng(seed).integers(0, 256, (n, h, w, 3), dtype=np.uint8)


@torch.no_grad()
def _decode(pipe, latents: torch.Tensor) -> np.ndarray:  # [1, T, C, h, w] -> [F, H, W, 3] float in [0, 1]
    return pipe.video_processor.postprocess_video(pipe.decode_latents(latents), output_type="np")[0]


class _Spy:
    """Records (z_t, t) of every transformer call: the first C input channels are the noisy latents."""

    def __init__(self, transformer):
        self.calls: list[tuple[torch.Tensor, int]] = []
        self.handle = transformer.register_forward_pre_hook(self.hook, with_kwargs=True)

    def hook(self, module, args, kwargs):
        z = kwargs["hidden_states"][:, :, :C].detach().clone()
        self.calls.append((z, int(kwargs["timestep"][0])))

    def close(self):
        self.handle.remove()


# ------------------------------------------------------------------------------------------ schedule
@pytest.mark.parametrize("window, overlap", [(9, 1), (9, 5), (17, 5), (17, 13), (49, 13), (49, 1), (81, 21)])
def test_window_schedule_covers_every_frame_on_the_latent_grid(window, overlap):
    for n in range(1, 260):
        plan = plan_windows(n, window, overlap)
        wins = plan.windows
        if n <= window:  # one window of the next 8k+1 frames
            assert plan.padded_frames == min(k for k in range(1, window + 1, 8) if k >= n)
            assert wins == [(0, plan.padded_frames)]
            continue
        assert plan.padded_frames == min(k for k in range(n, n + 4) if (k - 1) % 4 == 0)
        assert wins[0][0] == 0 and wins[-1][1] == plan.padded_frames
        assert all(e - s == window and s % 4 == 0 for s, e in wins)
        covered = np.zeros(plan.padded_frames, int)
        for s, e in wins:
            covered[s:e] += 1
        assert covered.min() >= 1  # every frame
        for k, ov in enumerate(plan.overlaps):
            assert ov >= overlap and (ov - 1) % 4 == 0, (n, plan)  # whole latent frames
            assert wins[k + 1][0] > wins[k][0]  # progress of at least one latent frame
        # the fewest windows: one less could not cover the clip with overlaps >= O
        assert window + (len(wins) - 2) * (window - overlap) < plan.padded_frames


def test_97_frames_with_the_default_49_window():
    plan = plan_windows(97, 49, default_overlap(49))
    assert default_overlap(49) == 13 and plan.padded_frames == 97
    assert plan.windows == [(0, 49), (24, 73), (48, 97)] and plan.overlaps == [25, 25]


def test_native_window_and_default_overlap():
    from types import SimpleNamespace

    assert native_window(SimpleNamespace(sample_frames=49)) == 49
    assert native_window(SimpleNamespace(sample_frames=81)) == 81
    assert native_window(SimpleNamespace(sample_frames=20)) == 17
    assert [default_overlap(w) for w in (9, 17, 49, 81)] == [5, 5, 13, 21]


@pytest.mark.parametrize(
    "window, overlap, mode, needle",
    [
        (50, None, "condition", "--window"),
        (1, None, "condition", "--window"),
        (17.0, None, "condition", "--window"),
        (None, 4, "condition", "--overlap"),
        (None, 0, "condition", "--overlap"),
        (17, 17, "condition", "--overlap"),
        (17, 21, "condition", "--overlap"),
        (None, None, "stitch", "--long-mode"),
    ],
)
def test_bad_long_options_are_refused(window, overlap, mode, needle):
    with pytest.raises(InputError, match=needle):
        check_long_options(window, overlap, mode)
    check_long_options(17, 13, "blend")
    with pytest.raises(InputError, match="native window of 9"):
        resolve_long_options(None, 9, "condition", native=9)
    assert resolve_long_options(None, None, "condition", native=49) == (49, 13)


# ------------------------------------------------------------------------------------------ cross-fade
def test_crossfade_is_linear_and_sums_to_one():
    w = crossfade_weights(5)
    np.testing.assert_allclose(w, [1 / 6, 2 / 6, 3 / 6, 4 / 6, 5 / 6], rtol=1e-6)
    np.testing.assert_allclose(w + w[::-1], 1.0, rtol=1e-6)  # the two windows' weights


def test_composite_of_constant_windows():
    """Window k is the constant k + 1: inside the overlap the video ramps linearly from one to the next."""
    canvas = np.zeros((29, 2, 2, 3), np.float32)
    filled = 0
    for k, s in enumerate((0, 8, 12)):
        filled = composite_window(canvas, filled, np.full((17, 2, 2, 3), k + 1.0, np.float32), s)
    assert filled == 29
    v = canvas[:, 0, 0, 0]
    expect = np.empty(29)
    expect[:8] = 1
    expect[8:17] = 1 + (np.arange(9) + 1) / 10  # 9 shared frames of windows 0 and 1
    expect[17:] = 2
    # window 2 (start 12) shares frames 12..24 with the video so far: 13 frames
    expect[12:25] = expect[12:25] + (3 - expect[12:25]) * (np.arange(13) + 1) / 14
    expect[25:] = 3
    np.testing.assert_allclose(v, expect, rtol=1e-6)
    with pytest.raises(ValueError, match="continue"):
        composite_window(canvas, 8, np.zeros((4, 2, 2, 3), np.float32), 10)


# ------------------------------------------------------------------------------------------ generation
@pytest.mark.parametrize("mode", ["condition", "blend"])
def test_97_frames_give_97_frames_deterministically(pipe, mode):
    g = _video(97, h=16, w=16)
    kw = dict(window=17, overlap=5, mode=mode, num_inference_steps=2)
    a = generate_video(pipe, g, seed=3, **kw)
    assert a.frames.shape == (97, 16, 16, 3) and a.frames.dtype == np.uint8
    assert len(a.records) == len(a.plan.starts) == 8
    assert [r.conditioned for r in a.records] == [False] + [mode == "condition"] * 7
    b = generate_video(pipe, g, seed=3, **kw)
    assert np.array_equal(a.frames, b.frames)
    c = generate_video(pipe, g, seed=4, **kw)
    assert not np.array_equal(a.frames, c.frames)


def test_condition_mode_inpaints_the_previous_windows_frames(pipe):
    """Window 2's known frames are the VAE latents of window 1's last frames; at every step the denoiser
    sees them noised to its timestep with the window's own z_T, and the window ends with them exactly."""
    g = _video(13)
    spy = _Spy(pipe.transformer)
    try:
        out = generate_video(
            pipe,
            g,
            seed=0,
            window=9,
            overlap=5,
            num_inference_steps=STEPS,
            guidance_scale=1.0,
            keep_latents=True,
        )
    finally:
        spy.close()
    assert out.plan.windows == [(0, 9), (4, 13)]
    first, second = out.records
    assert second.known_frames == 5 and second.conditioned
    # the prefix: window 1's generated frames 4..8 (its last 5), encoded as a clip of their own
    frames0 = _decode(pipe, first.latents)
    ref = pipe.encode_video(frames_to_tensor(frames0[4:9])[None])
    assert second.prefix_latents.shape == (1, 2, C, 4, 4)
    torch.testing.assert_close(second.prefix_latents, ref, rtol=0, atol=1e-6)
    p = second.prefix_latents.shape[1]
    assert torch.equal(second.latents[:, :p], second.prefix_latents)  # the output keeps them exactly
    # the denoiser's inputs: STEPS calls per window
    assert len(spy.calls) == 2 * STEPS
    calls1 = spy.calls[STEPS:]
    alphas = pipe.scheduler.alphas_cumprod
    z0, t0 = calls1[0]
    a0 = alphas[t0]
    eps = (z0[:, :p] - a0.sqrt() * second.prefix_latents) / (1 - a0).sqrt()  # z_T of the known frames
    for z, t in calls1:
        a = alphas[t]
        torch.testing.assert_close(z[:, :p], a.sqrt() * second.prefix_latents + (1 - a).sqrt() * eps)
    # ... and that z_T is the clip's one noise: window 1's latents 1, 2 (window 2 starts at frame 4)
    torch.testing.assert_close(eps, spy.calls[0][0][:, 1 : 1 + p], rtol=0, atol=1e-5)


def test_blend_mode_windows_start_from_the_same_noise_and_see_no_prefix(pipe):
    spy = _Spy(pipe.transformer)
    try:
        out = generate_video(
            pipe, _video(13), seed=0, window=9, overlap=5, mode="blend", num_inference_steps=2
        )
    finally:
        spy.close()
    assert [r.conditioned for r in out.records] == [False, False]
    (z_a, _), (z_b, _) = spy.calls[0], spy.calls[2]  # step 0 of each window: z_T
    assert torch.equal(z_b[:, :2], z_a[:, 1:])  # window 2's latent j is window 1's latent 1 + j
    assert not torch.equal(z_b[:, 2], z_a[:, 2])


def test_output_is_the_crossfade_of_the_decoded_windows(pipe):
    g = _video(21)
    out = generate_video(
        pipe, g, seed=1, window=9, overlap=5, mode="blend", num_inference_steps=2, keep_latents=True
    )
    video = np.zeros((21, 32, 32, 3), np.float64)
    weight = np.zeros(21)
    end = 0
    for rec in out.records:
        dec = _decode(pipe, rec.latents)
        shared = end - rec.start
        for j in range(rec.stop - rec.start):
            f = rec.start + j
            if j < shared:  # the test's own cross-fade: linear over the shared frames
                w = (j + 1) / (shared + 1)
                video[f] = (1 - w) * video[f] + w * dec[j]
            else:
                video[f] = dec[j]
            weight[f] = 1
        end = rec.stop
    assert weight.min() == 1
    expect = np.round(np.clip(video, 0, 1) * 255)
    assert np.abs(out.frames.astype(float) - expect).max() <= 1  # float32 vs float64 rounding


@pytest.mark.parametrize("n, window", [(9, None), (17, 17)])
def test_one_window_clip_is_the_single_window_call_bit_for_bit(pipe, n, window):
    g = _video(n, seed=5)
    kw = dict(num_inference_steps=2, guidance_scale=6.0)
    old = pipe(g, prompt="a dog", generator=torch.Generator().manual_seed(7), output_type="np", **kw).frames[
        0
    ]
    old = (np.clip(old, 0.0, 1.0) * 255.0).round().astype(np.uint8)
    new = generate_video(pipe, g, seed=7, window=window, prompt="a dog", **kw)
    assert len(new.records) == 1 and np.array_equal(new.frames, old)
    (lib,) = generate_from_guidance([g], "unused", prompt="a dog", seed=7, pipe=pipe, window=window, **kw)
    assert np.array_equal(lib, old)


@pytest.mark.parametrize("n", [1, 3, 10])
def test_short_clips_are_padded_with_their_last_frame_and_trimmed(pipe, n):
    g = _video(n, seed=2)
    out = generate_video(pipe, g, seed=0, window=17, num_inference_steps=2)
    padded = out.plan.padded_frames
    assert out.frames.shape[0] == n and padded == (1 if n == 1 else 9 if n < 10 else 17)
    held = np.concatenate([g, np.repeat(g[-1:], padded - n, axis=0)])
    ref = generate_video(pipe, held, seed=0, window=17, num_inference_steps=2)
    assert np.array_equal(out.frames, ref.frames[:n])


def test_long_clip_with_temporal_patches_and_the_dpm_scheduler():
    """CogVideoX 1.5 (p_t = 2: one padding latent in front of each window) with CogVideoX-5b's DPM scheduler:
    the prefix still lands on the window's first latent frames and survives the multistep update."""
    pipe = _pipe(TinySpec(num_layers=1, rotary=True, head_dim=16, patch_size_t=2), dpm=True)
    out = generate_video(
        pipe, _video(23), seed=0, window=9, overlap=5, num_inference_steps=3, keep_latents=True
    )
    assert out.frames.shape == (23, 32, 32, 3) and out.plan.padded_frames == 25
    for rec in out.records[1:]:
        p = rec.prefix_latents.shape[1]
        assert rec.latents.shape[1] == 3 and torch.equal(rec.latents[:, :p], rec.prefix_latents)


def test_pipeline_refuses_a_bad_prefix(pipe):
    g = _video(9)
    for prefix, match in [
        (torch.zeros(1, 3, C, 4, 4), "1..2"),
        (torch.zeros(1, 1, C, 4, 5), "prefix_latents"),
    ]:
        with pytest.raises(ValueError, match=match):
            pipe(g, num_inference_steps=1, prefix_latents=prefix, output_type="latent")


def test_cfg_with_the_prompt_equal_to_the_negative_prompt_is_skipped_without_changing_the_video(tmp_path):
    """Both CFG branches see the same render and the same text: one pass per step gives the same frames."""
    from gsdit.dit.generate import effective_guidance_scale, generate_videos, load_pipeline
    from gsdit.dit.long import generate_video
    from gsdit.dit.tiny import save_tiny_gsdit

    assert effective_guidance_scale("", None, 6.0) == 1.0
    assert effective_guidance_scale(None, "", 6.0) == 1.0
    assert effective_guidance_scale("a cat", None, 6.0) == 6.0
    assert effective_guidance_scale("a cat", "a cat", 6.0) == 1.0
    assert effective_guidance_scale("", None, 1.0) == 1.0
    pipe = load_pipeline(save_tiny_gsdit(tmp_path / "dit"), device="cpu")
    T = pipe.transformer.config.sample_frames
    H, W = 8 * pipe.transformer.config.sample_height, 8 * pipe.transformer.config.sample_width
    guide = np.random.default_rng(0).integers(0, 256, (T, H, W, 3), dtype=np.uint8)
    sizes = []

    def batch(module, args, kwargs):
        sizes.append(int((kwargs.get("hidden_states") if "hidden_states" in kwargs else args[0]).shape[0]))

    hook = pipe.transformer.register_forward_pre_hook(batch, with_kwargs=True)
    full = generate_video(pipe, guide, seed=3, prompt="", num_inference_steps=2, guidance_scale=6.0).frames
    assert sizes == [2, 2]  # CFG: the conditional and unconditional branch in one doubled batch per step
    sizes.clear()
    (fast,) = generate_videos(
        [guide], None, prompt="", num_inference_steps=2, guidance_scale=6.0, seed=3, pipe=pipe
    )
    hook.remove()
    assert sizes == [1, 1]  # skipped: one branch per step
    assert np.abs(fast.frames.astype(int) - full).max() <= 1


def test_long_clip_with_a_vae_that_compresses_time_by_two():
    """A ×2 temporal VAE (like weights/gsdit-vae-cpu-t2): 9-frame windows have 5 latent frames, a window
    starting at frame 4 takes the clip's noise from latent 2 on, and the 5 known frames are 3 latents."""
    pipe = _pipe(TinySpec(num_layers=1, vae_temporal=2))
    assert pipe.vae_scale_factor_temporal == 2
    spy = _Spy(pipe.transformer)
    try:
        blend = generate_video(
            pipe, _video(13), seed=0, window=9, overlap=5, mode="blend", num_inference_steps=2
        )
    finally:
        spy.close()
    assert blend.frames.shape == (13, 32, 32, 3) and blend.plan.windows == [(0, 9), (4, 13)]
    (z_a, _), (z_b, _) = spy.calls[0], spy.calls[2]
    assert z_a.shape[1] == z_b.shape[1] == 5
    assert torch.equal(z_b[:, :3], z_a[:, 2:])  # window 2's latent j is the clip's latent 4/2 + j
    cond = generate_video(
        pipe, _video(21), seed=0, window=9, overlap=5, num_inference_steps=2, keep_latents=True
    )
    assert cond.frames.shape == (21, 32, 32, 3)
    for rec in cond.records[1:]:
        assert rec.prefix_latents.shape[1] == 3 and torch.equal(rec.latents[:, :3], rec.prefix_latents)
