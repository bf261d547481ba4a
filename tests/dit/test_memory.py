"""Parameter counts of the CogVideoX bases built on the meta device, and the meta-device memory traces.

Expected counts come from outside the code under test: published sizes of the checkpoints, closed-form
counts written from the architecture (below), and sums over real (tiny) models on the CPU.

Published sizes (hub safetensors at 2 bytes per parameter and the model cards), rounded to 3 significant
digits: CogVideoX-2b transformer 1.69B (3.39 GB), CogVideoX-5b transformer 5.57B (11.1 GB), T5-XXL encoder
4.76B (9.52 GB), VAE 0.216B (431 MB). Tolerance 0.5 % for the transformers and T5: above the rounding of a
3-digit figure (≤ 0.3 %), below what one block or layer more or less would change (2b: 1/30 = 3.3 %, 5b:
1/42 = 2.4 %, T5: 1/24 = 4 %). VAE 1 %: one of its 512-channel resnets is 6.5 % (a 128-channel one, 0.4 %,
is left to the exact tiny-model check).
"""

from __future__ import annotations

import json
import os

import pytest
import torch
import torch.nn.functional as F
from torch import nn

from gsdit.dit.memory import (
    GUIDANCE_CHANNELS,
    component_counts,
    count_module,
    meta_text_encoder,
    meta_transformer,
    meta_vae,
)
from gsdit.dit.memory_configs import MODELS, T5_V1_1_XXL, TRANSFORMER_2B, VAE_2B, ModelConfigs
from gsdit.dit.memory_trace import LiveBytes, fused_attention
from gsdit.errors import InputError

PUBLISHED = {  # model: (transformer, T5 encoder, VAE) parameters
    "2b": (1.69e9, 4.76e9, 2.16e8),
    "5b": (5.57e9, 4.76e9, 2.16e8),
    "1.5-5b": (5.57e9, 4.76e9, 2.16e8),  # the 5b's 42 × 3072 blocks; its patch embedding differs slightly
}

TINY = ModelConfigs(
    "tiny",
    "",
    dict(
        TRANSFORMER_2B,
        num_attention_heads=2,
        attention_head_dim=16,
        text_embed_dim=32,
        num_layers=2,
        time_embed_dim=16,
        max_text_seq_length=16,
        sample_width=8,
        sample_height=8,
        sample_frames=9,
    ),
    dict(
        VAE_2B,
        block_out_channels=[8, 8, 8, 8],
        layers_per_block=1,
        norm_num_groups=2,
        sample_height=64,
        sample_width=64,
    ),
    dict(T5_V1_1_XXL, vocab_size=64, d_model=32, d_kv=8, d_ff=64, num_layers=1, num_heads=4),
    (9, 64, 64),
    max_text_len=16,
)


@pytest.fixture(scope="module")
def counts():
    return {name: component_counts(name) for name in MODELS}


# ----------------------------------------------------------------------------------- closed-form counts
def transformer_params(cfg: dict, extra_in: int = 0) -> int:
    """CogVideoXTransformer3DModel's parameters, written out from its layers."""
    d = cfg["num_attention_heads"] * cfg["attention_head_dim"]
    e, p, pt = cfg["time_embed_dim"], cfg["patch_size"], cfg.get("patch_size_t") or 1
    k = (cfg["in_channels"] + extra_in) * pt * p * p
    out = cfg["out_channels"] * pt * p * p
    patch = k * d + d  # conv (1.0) or linear (1.5; diffusers gives it a bias whatever patch_bias says)
    text = cfg["text_embed_dim"] * d + d
    time = d * e + e + e * e + e
    ada_zero = e * 6 * d + 6 * d + 2 * d  # silu → linear to 6 modulations, LayerNorm with affine
    attn = 4 * (d * d + d) + 2 * 2 * cfg["attention_head_dim"]  # q k v out, with biases; q/k LayerNorms
    ff = d * 4 * d + 4 * d + 4 * d * d + d
    block = 2 * ada_zero + attn + ff
    head = 2 * d + (e * 2 * d + 2 * d) + 2 * d + d * out + out  # norm_final, AdaLayerNorm, proj_out
    return patch + text + time + cfg["num_layers"] * block + head


def t5_encoder_params(cfg: dict) -> int:
    """T5EncoderModel's parameters: embedding, layers (attention, gated or plain FFN, 2 RMS norms),
    relative position buckets of layer 0, final norm."""
    d, inner = cfg["d_model"], cfg["num_heads"] * cfg["d_kv"]
    ffn = (3 if cfg["feed_forward_proj"].startswith("gated") else 2) * d * cfg["d_ff"]
    layer = 4 * d * inner + ffn + 2 * d
    return (
        cfg["vocab_size"] * d
        + cfg["num_layers"] * layer
        + cfg["relative_attention_num_buckets"] * cfg["num_heads"]
        + d
    )


@pytest.mark.parametrize("name", list(MODELS))
def test_counts_match_the_architecture_exactly(counts, name):
    cfg = MODELS[name]
    assert counts[name]["transformer"].params == transformer_params(cfg.transformer)
    assert counts[name]["transformer_gsdit"].params == transformer_params(cfg.transformer, GUIDANCE_CHANNELS)
    assert counts[name]["text_encoder"].params == t5_encoder_params(cfg.text_encoder)


@pytest.mark.parametrize("name", list(MODELS))
def test_counts_match_published_sizes(counts, name):
    tr, t5, vae = PUBLISHED[name]
    c = counts[name]
    assert c["transformer"].params == pytest.approx(tr, rel=0.005)
    assert c["text_encoder"].params == pytest.approx(t5, rel=0.005)
    assert c["vae"].params == pytest.approx(vae, rel=0.01)
    assert c["vae"].params == c["vae_encoder"].params + c["vae_decoder"].params  # no quant convs


@pytest.mark.parametrize("name", list(MODELS))
def test_widening_adds_exactly_the_guidance_weights(counts, name):
    cfg = MODELS[name].transformer
    hidden = cfg["num_attention_heads"] * cfg["attention_head_dim"]
    p, pt = cfg["patch_size"], cfg.get("patch_size_t") or 1
    added = counts[name]["transformer_gsdit"].params - counts[name]["transformer"].params
    assert added == 16 * pt * p * p * hidden
    assert added == {"2b": 122_880, "5b": 196_608, "1.5-5b": 393_216}[name]  # 16·4·1920, 16·4·3072, 16·8·3072


def test_bytes_per_dtype(counts):
    t5 = counts["2b"]["text_encoder"]
    assert t5.weight_bytes("fp32") == 4 * t5.params and t5.weight_bytes("bf16") == 2 * t5.params
    # T5: everything but the 32128 × 4096 embedding, the norms and the position buckets is an nn.Linear
    assert t5.params - t5.linear_weight_params == 32128 * 4096 + 49 * 4096 + 32 * 64
    assert t5.weight_bytes("int8/fp8") == t5.linear_weight_params + 2 * (t5.params - t5.linear_weight_params)
    # in fp16, from_pretrained keeps T5's 24 `wo` projections (4096 × 10240 each) in fp32
    assert t5.fp16_kept_fp32_params == 24 * 10240 * 4096
    assert t5.weight_bytes("fp16") == 2 * t5.params + 2 * 24 * 10240 * 4096
    tr = counts["2b"]["transformer"]
    assert tr.buffer_elems == (226 + 13 * 30 * 45) * 1920  # the sin-cos table for 49 × 480 × 720
    assert tr.weight_bytes("fp16") == 2 * (tr.params + tr.buffer_elems)
    assert counts["5b"]["transformer"].buffer_elems == 0  # RoPE: no table
    assert t5.largest_module == "shared" and t5.largest_module_params == 32128 * 4096
    with pytest.raises(InputError, match="dtype"):
        t5.weight_bytes("int4")


def test_count_module_by_hand():
    m = nn.Sequential(nn.Linear(4, 3), nn.Conv1d(3, 2, 1))
    m.register_buffer("table", torch.zeros(5))
    c = count_module(m, "toy")
    assert (c.params, c.buffer_elems, c.linear_weight_params) == (12 + 3 + 6 + 2, 5, 12)
    assert (c.largest_module, c.largest_module_params) == ("0", 15)
    assert c.weight_bytes("fp32") == 4 * 28 and c.weight_bytes("int8/fp8") == 12 + 2 * (11 + 5)
    m._keep_in_fp32_modules = ["1"]  # as transformers names modules to keep in fp32 under fp16
    c = count_module(m)
    assert c.fp16_kept_fp32_params == 8 and c.weight_bytes("fp16") == 2 * 28 + 2 * 8


def _public(config) -> dict:
    return {k: v for k, v in dict(config).items() if not k.startswith("_")}


def test_meta_counts_equal_real_tiny_models():
    """The meta builders and count_module agree with sum(p.numel()) of tiny real models on the CPU."""
    from gsdit.dit.tiny import TinySpec, tiny_components
    from gsdit.dit.widen import widen_patch_embed

    for spec in (TinySpec(), TinySpec(rotary=True, patch_size_t=2)):
        parts = tiny_components(spec)
        real_tr, real_vae, real_te = parts["transformer"], parts["vae"], parts["text_encoder"]
        base_n = sum(p.numel() for p in real_tr.parameters())
        meta_base = meta_transformer(_public(real_tr.config))
        assert count_module(meta_base).params == base_n == transformer_params(_public(real_tr.config))
        widen_patch_embed(real_tr, extra_channels=GUIDANCE_CHANNELS)
        meta_wide = meta_transformer(_public(meta_base.config), GUIDANCE_CHANNELS)
        assert count_module(meta_wide).params == sum(p.numel() for p in real_tr.parameters())
        assert count_module(meta_vae(_public(real_vae.config))).params == sum(
            p.numel() for p in real_vae.parameters()
        )
        meta_te = meta_text_encoder(real_te.config.to_dict())
        assert count_module(meta_te).params == sum(p.numel() for p in real_te.parameters())
        assert count_module(real_tr).params == sum(p.numel() for p in real_tr.parameters())


def _rss_bytes() -> int:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")


@pytest.mark.skipif(not os.path.exists("/proc/self/statm"), reason="needs /proc")
def test_meta_instantiation_allocates_nothing():
    before = _rss_bytes()
    models = [meta_text_encoder(T5_V1_1_XXL), meta_transformer(MODELS["5b"].transformer, GUIDANCE_CHANNELS)]
    models.append(meta_vae(MODELS["1.5-5b"].vae))
    grown = _rss_bytes() - before
    for m in models:
        assert all(t.is_meta for t in (*m.parameters(), *m.buffers()))
    assert grown < 1 << 30, f"resident memory grew by {grown / 2**30:.1f} GiB (real weights: ~42 GiB fp32)"


# ------------------------------------------------------------------------------------------ the tracer
def test_live_bytes_by_hand():
    x = torch.empty(1000, device="meta")  # created outside: not counted
    with LiveBytes() as m:
        a = x * 2  # 4000 B
        b = a.view(10, 100)  # a view: nothing new
        c = b + 1  # 4000 B more: 8000 alive
        del a, b  # 4000 alive
        c.exp_()  # in place: nothing new
        d = torch.empty(250, dtype=torch.float64, device="meta")  # 2000 B: 6000 alive
        assert m.cur == 6000
        del d
    assert (m.peak, m.cur) == (8000, 4000)
    del c
    assert m.cur == 0


def test_live_bytes_sees_tensors_only_autograd_keeps():
    x = torch.empty(1000, device="meta", requires_grad=True)
    with LiveBytes() as m:
        y = (x * 2).exp()  # mul's output dies at once; exp keeps its output for backward
        out = y.sum()
        del y
        assert m.cur == 4000 + 4  # exp's result (saved), the sum
        m.reset_peak()
        out.backward()
    assert m.peak > 4000 and m.cur <= 4 + 4000  # x.grad (4000 B) is alive after; the saved result is freed


def test_fused_attention_allocates_like_flash():
    b, h, s, d = 1, 2, 1024, 8
    q, k, v = (torch.empty(b, h, s, d, device="meta", dtype=torch.bfloat16) for _ in range(3))
    with fused_attention(), LiveBytes() as m:
        out = F.scaled_dot_product_attention(q, k, v)
    assert out.shape == (b, h, s, d) and out.dtype == torch.bfloat16
    assert m.peak == b * h * s * d * 2 + b * h * s * 4  # output + fp32 log-sum-exp
    with LiveBytes() as m:  # outside the context: PyTorch's own attention (here its S×S math path)
        F.scaled_dot_product_attention(q, k, v)
    assert m.peak >= b * h * s * s * 2
    qg = q.detach().requires_grad_()
    with fused_attention():
        F.scaled_dot_product_attention(qg, k, v).sum().backward()
    assert qg.grad.shape == q.shape


def test_meta_trace_equals_the_cpu_run():
    """The bytes a meta-device run allocates are those the same run allocates on a real device (CPU)."""
    cfg = dict(TINY.vae)
    real = meta_vae(cfg).to_empty(device="cpu")
    with torch.no_grad():
        for p in real.parameters():
            p.normal_(0, 0.02)
    meta = meta_vae(cfg)
    peaks = []
    for model, device in ((real, "cpu"), (meta, "meta")):
        z = torch.zeros(1, 16, 3, 4, 4, device=device)
        with torch.no_grad(), LiveBytes() as m:
            model.decode(z)
        peaks.append(m.peak)
    assert peaks[0] == peaks[1] > 0


# ---------------------------------------------------------------------------------------- the estimates
@pytest.fixture(scope="module")
def tiny_report():
    from gsdit.dit.memory_estimate import estimate

    return estimate(TINY, 9, 64, 64)


def test_inference_peaks_follow_the_documented_formulas():
    """Each mode's peak, worked out by hand for made-up weights and stage activations."""
    from gsdit.dit.memory_estimate import inference_peaks

    w = {"text_encoder": 100, "transformer": 50, "vae": 10}
    a = dict(text=1, encode=40, step=30, decode=60, encode_tiled=20, decode_tiled=15, encode_tiled_sliced=2)
    a["carried"] = 3
    peaks = inference_peaks(w, buffers=4, largest_module=7, a=a, errors={})
    assert peaks["none"] == {"peak_bytes": 160 + 60 + 3, "stage": "decode"}
    # max(T5 + text, T5 + VAE + encode, transformer + VAE + step, VAE + decode) + carried
    assert peaks["model_cpu_offload"] == {"peak_bytes": max(101, 150, 90, 70) + 3, "stage": "encode"}
    assert peaks["model_cpu_offload+vae_tiling"]["peak_bytes"] == max(101, 130, 90, 25) + 3
    assert peaks["model_cpu_offload+vae_tiling+vae_slicing"] == {
        "peak_bytes": max(101, 112, 90, 25) + 3,
        "stage": "encode_tiled_sliced",
    }
    assert peaks["sequential_cpu_offload"] == {"peak_bytes": 7 + 4 + 60 + 3, "stage": "decode"}
    failed = inference_peaks(w, 4, 7, {k: v for k, v in a.items() if k != "encode"}, {"encode": "boom"})
    assert failed["none"]["peak_bytes"] is None and failed["none"]["error"] == "boom"
    assert failed["model_cpu_offload"]["peak_bytes"] is None
    assert failed["model_cpu_offload+vae_tiling"]["peak_bytes"] == 133


def test_tiny_estimate(tiny_report):
    from gsdit.dit.memory_estimate import INFERENCE_MODES

    r = json.loads(json.dumps(tiny_report))  # JSON-able
    inf = r["inference"]
    assert set(inf["modes"]) == set(INFERENCE_MODES) and not inf["stage_errors"]
    act = inf["stage_activation_bytes"]
    # 64×64 is twice the tiny VAE's tile (sample 64 / 2): tiling must lower the decode; slicing (one clip
    # of the 3 guidance frames at a time) the encode
    assert act["decode_tiled"] < act["decode"] and act["encode_tiled_sliced"] < act["encode_tiled"]
    # the denoiser step returns at least the fp32 prediction of the CFG batch: [2, 3, 16, 8, 8] · 4 bytes
    assert act["step"] >= 2 * 3 * 16 * 8 * 8 * 4
    for mode in INFERENCE_MODES:
        assert inf["modes"][mode]["peak_bytes"] > 0
    assert inf["modes"]["model_cpu_offload"]["peak_bytes"] <= inf["modes"]["none"]["peak_bytes"]
    assert r["workload"] == {
        "frames": 9, "height": 64, "width": 64, "latent_frames": 3, "latent_size": [8, 8],
        "video_tokens": 3 * 4 * 4, "text_tokens": 16, "cfg_batch": 2,
    }  # fmt: skip


def test_training_estimate(tiny_report):
    tr = tiny_report["training"]
    p = tr["trainable_params"]
    assert p == transformer_params(TINY.transformer, GUIDANCE_CHANNELS)
    traced = tr["traced_bytes"]
    # AdamW(foreach) on a first step allocates m and v (fp32) and √v for all parameters at once: 3 × 4P,
    # plus one 4-byte step counter per tensor
    n_tensors = len(list(meta_transformer(TINY.transformer, GUIDANCE_CHANNELS).parameters()))
    assert 12 * p <= traced["opt"] <= 12 * p + 8 * n_tensors
    assert traced["bwd"] >= 4 * p  # all fp32 gradients exist by the end of backward
    assert tr["phases"]["optimizer"] == 8 * p + traced["opt"]
    assert tr["peak_bytes"] == max(tr["phases"].values())


def test_workload_is_checked():
    from gsdit.dit.memory_estimate import Workload, estimate

    with pytest.raises(InputError, match="frames"):
        Workload(50, 320, 512)
    with pytest.raises(InputError, match="size"):
        Workload(49, 300, 512)
    with pytest.raises(InputError, match="model"):
        estimate("7b")


def test_cli_memory_json_and_markdown(tmp_path, capsys, monkeypatch):
    from cli_run import run

    monkeypatch.setitem(MODELS, "tiny", TINY)
    out = tmp_path / "memory.json"
    code, stdout, _ = run(["dit", "memory", "--model", "tiny", "--json", "--out", out], capsys)
    assert code == 0
    printed = json.loads(stdout)
    assert printed == json.loads(out.read_text())
    assert printed[0]["model"] == "tiny" and printed[0]["workload"]["frames"] == 9
    code, stdout, _ = run(["dit", "memory", "--model", "tiny", "--no-training", "--size", "48x32"], capsys)
    assert code == 0
    assert (
        "| tiny | T5-XXL encoder |" in stdout and "tiny 9×48×32" in stdout and "training step" not in stdout
    )
