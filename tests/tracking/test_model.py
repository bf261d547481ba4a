"""D3D-PT network pieces, weights, initialisation and predictor, on tiny CPU inputs.

Every expected value is computed here from first principles (a slow NumPy lookup, a brute-force nearest
track, a known translation), never taken from the code under test.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from scipy.ndimage import gaussian_filter

from gsdit.errors import InputError
from gsdit.tracking.corr import CorrPyramid, corr_lookup_reference
from gsdit.tracking.depth_branch import LogDepthPyramid
from gsdit.tracking.encoder import Encoder
from gsdit.tracking.init import SparseGridTracks, lk_grid_tracks, nearest_dense
from gsdit.tracking.model import D3DPT, VARIANTS, D3DPTConfig
from gsdit.tracking.predictor import D3DPTPredictor
from gsdit.tracking.update import ConvGRU, Head, MotionEncoder, convex_upsample
from gsdit.tracking.weights import load_weights, save_weights

TINY = dict(feature_dim=16, context_dim=16, hidden_dim=16, motion_dim=24, widths=(8, 8, 16), corr_levels=2)


def _tiny(variant: str = "d3dpt", **kw) -> D3DPT:
    torch.manual_seed(0)
    return D3DPT(D3DPTConfig(variant=variant, **{**TINY, **kw})).eval()


def _perturb_heads(model: D3DPT, seed: int = 1) -> D3DPT:
    """Give the zero-initialised last layers random weights, so that the update does something."""
    g = torch.Generator().manual_seed(seed)
    heads = [model.flow_head, model.vis_head] + ([] if model.depth is None else [model.depth.head])
    with torch.no_grad():
        for h in heads:
            h.c2.weight.copy_(0.05 * torch.randn(h.c2.weight.shape, generator=g))
            h.c2.bias.copy_(0.05 * torch.randn(h.c2.bias.shape, generator=g))
    return model


def _texture(h: int, w: int, seed: int = 0, sigma: float = 2.0) -> np.ndarray:  # [h, w, 3] uint8
    rng = np.random.default_rng(seed)
    x = gaussian_filter(rng.random((h, w, 3)), (sigma, sigma, 0))
    x = (x - x.min()) / (x.max() - x.min())
    return (255 * x).round().astype(np.uint8)


def _translated_video(H: int, W: int, T: int, q: int, d: tuple[int, int], margin: int = 24) -> np.ndarray:
    """Crops of a larger texture: the content of frame t is that of frame q moved by (t − q)·d px."""
    big = _texture(H + 2 * margin, W + 2 * margin)
    dx, dy = d
    out = []
    for t in range(T):
        y0, x0 = margin - (t - q) * dy, margin - (t - q) * dx
        out.append(big[y0 : y0 + H, x0 : x0 + W])
    return np.stack(out)


def _grid(H: int, W: int) -> np.ndarray:  # [H, W, 2] pixel centres
    return np.stack(np.meshgrid(np.arange(W) + 0.5, np.arange(H) + 0.5), -1).astype(np.float32)


# --------------------------------------------------------------------------------------------------
# corr.py


def _lookup_numpy(f1: np.ndarray, f2: np.ndarray, coords: np.ndarray, levels: int, r: int) -> np.ndarray:
    """Windowed pyramid lookup written from the definition: pooled targets, bilinear, zero outside."""
    D, h, w = f1.shape
    K = (2 * r + 1) ** 2
    out = np.zeros((levels * K, h, w))
    for lvl in range(levels):
        s = 2**lvl
        ft = f2.reshape(D, h // s, s, w // s, s).mean((2, 4))
        hh, ww = ft.shape[1:]
        for i in range(h):
            for j in range(w):
                cx, cy = coords[:, i, j] / s
                k = lvl * K
                for dy in range(-r, r + 1):
                    for dx in range(-r, r + 1):
                        x, y = cx + dx, cy + dy
                        x0, y0 = int(np.floor(x)), int(np.floor(y))
                        v = np.zeros(D)
                        for yy, xx in ((y0, x0), (y0, x0 + 1), (y0 + 1, x0), (y0 + 1, x0 + 1)):
                            wgt = (1 - abs(x - xx)) * (1 - abs(y - yy))
                            if 0 <= yy < hh and 0 <= xx < ww:
                                v += wgt * ft[:, yy, xx]
                        out[k, i, j] = f1[:, i, j] @ v / np.sqrt(D)
                        k += 1
    return out


def test_corr_pyramid_matches_references():
    g = torch.Generator().manual_seed(0)
    B, D, h, w, levels, r = 1, 8, 8, 8, 3, 2
    f1, f2 = torch.randn(B, D, h, w, generator=g), torch.randn(B, D, h, w, generator=g)
    coords = torch.rand(B, 2, h, w, generator=g) * 12 - 2  # non-integer, some outside [0, 7]
    assert (coords < 0).any() and (coords > h - 1).any()
    pyr = CorrPyramid(f1, f2, levels, r)
    got = pyr(coords)
    assert got.shape == (B, levels * (2 * r + 1) ** 2, h, w) and pyr.channels == got.shape[1]
    ref = corr_lookup_reference(f1, f2, coords, levels, r)
    torch.testing.assert_close(got, ref, atol=1e-5, rtol=1e-5)
    f1n, f2n, cn = (a[0].double().numpy() for a in (f1, f2, coords))
    mine = _lookup_numpy(f1n, f2n, cn, levels, r)
    np.testing.assert_allclose(got[0].numpy(), mine, atol=1e-5)
    # Far outside every level the window reads only zero padding.
    far = torch.full((B, 2, h, w), 1000.0)
    assert pyr(far).abs().max() == 0


def test_corr_centre_tap_is_scaled_dot_product():
    g = torch.Generator().manual_seed(1)
    D, h, w, r = 8, 8, 8, 2
    f1, f2 = torch.randn(1, D, h, w, generator=g), torch.randn(1, D, h, w, generator=g)
    u = torch.randint(0, w, (h, w), generator=g)
    v = torch.randint(0, h, (h, w), generator=g)
    out = CorrPyramid(f1, f2, levels=2, radius=r)(torch.stack([u, v])[None].float())
    centre = r * (2 * r + 1) + r  # level 0, δ = (0, 0)
    for i, j in [(0, 0), (3, 5), (7, 7), (6, 1)]:
        want = float(f1[0, :, i, j] @ f2[0, :, v[i, j], u[i, j]]) / D**0.5
        assert abs(float(out[0, centre, i, j]) - want) < 1e-5


# --------------------------------------------------------------------------------------------------
# update.py, encoder.py


def test_convex_upsample_constant_nearest_and_shift():
    g = torch.Generator().manual_seed(2)
    B, C, h, w, f = 2, 3, 3, 4, 8
    const = torch.full((B, C, h, w), 1.75)
    mask = 10 * torch.randn(B, 9 * f * f, h, w, generator=g)
    up = convex_upsample(const, mask, f)
    assert up.shape == (B, C, f * h, f * w)
    torch.testing.assert_close(up, torch.full_like(up, 1.75))

    x = torch.randn(B, C, h, w, generator=g)
    pick = torch.zeros(B, 9 * f * f, h, w)
    pick[:, 4 * f * f : 5 * f * f] = 100.0  # tap 4 of the 3×3 neighbourhood: the cell itself
    nearest = x.repeat_interleave(f, 2).repeat_interleave(f, 3)
    torch.testing.assert_close(convex_upsample(x, pick, f), nearest)

    right = torch.zeros(B, 9 * f * f, h, w)
    right[:, 5 * f * f : 6 * f * f] = 100.0  # tap 5: the right neighbour (edge replicated)
    shifted = torch.cat([x[..., 1:], x[..., -1:]], -1)
    torch.testing.assert_close(
        convex_upsample(x, right, f), shifted.repeat_interleave(f, 2).repeat_interleave(f, 3)
    )


def test_update_block_shapes():
    B, h, w = 2, 3, 5
    corr_ch, hidden, inp = 2 * 25, 16, 40
    me = MotionEncoder(corr_ch, out=24, extra=2)
    m = me(torch.randn(B, 2, h, w), torch.randn(B, corr_ch, h, w), torch.randn(B, 2, h, w))
    assert m.shape == (B, 24, h, w)
    gru = ConvGRU(hidden, inp)
    net = gru(torch.tanh(torch.randn(B, hidden, h, w)), torch.randn(B, inp, h, w))
    assert net.shape == (B, hidden, h, w)
    assert net.abs().max() <= 1  # a convex mix of tanh(h0) ∈ (−1, 1) and tanh(·)
    head = Head(hidden, 7, mid=12, scale=0.5)
    assert head(net).shape == (B, 7, h, w)


@pytest.mark.parametrize("norm", ["instance", "group", "none"])
def test_encoder_shape(norm):
    enc = Encoder(4, 16, (8, 8, 16), norm=norm)
    assert enc(torch.randn(2, 4, 32, 48)).shape == (2, 16, 4, 6)


# --------------------------------------------------------------------------------------------------
# depth_branch.py


def test_log_depth_pyramid_window_centre_and_mask():
    g = torch.Generator().manual_seed(3)
    H, W, levels, r = 16, 24, 3, 2
    K = (2 * r + 1) ** 2
    ell = torch.randn(1, 1, H, W, generator=g)
    valid = torch.ones(1, 1, H, W, dtype=torch.bool)
    pyr = LogDepthPyramid(ell, valid, levels, r)
    assert pyr.channels == 2 * levels * K
    px = torch.randint(0, W, (3, 4), generator=g)
    py = torch.randint(0, H, (3, 4), generator=g)
    cur = torch.randn(1, 1, 3, 4, generator=g)
    out = pyr(torch.stack([px, py])[None].float(), cur)
    assert out.shape == (1, 2 * levels * K, 3, 4)
    c = r * (2 * r + 1) + r
    torch.testing.assert_close(out[0, c], ell[0, 0, py, px] - cur[0, 0])  # level-0 value at the centre
    torch.testing.assert_close(out[0, K + c], torch.ones(3, 4))  # its mask
    # Level 1 at the centre of a 2×2 block (integer-centred 2k + 0.5) reads the block mean.
    bk = torch.tensor([[0, 3], [5, 2]])
    xy = torch.stack([2 * bk[1] + 0.5, 2 * bk[0] + 0.5]).view(1, 2, 1, 2).float()
    out1 = pyr(xy, torch.zeros(1, 1, 1, 2))
    for n in range(2):
        i, j = int(bk[0, n]), int(bk[1, n])
        want = ell[0, 0, 2 * i : 2 * i + 2, 2 * j : 2 * j + 2].mean()
        assert abs(float(out1[0, 2 * K + c, 0, n]) - float(want)) < 1e-5


def test_log_depth_pyramid_holes():
    g = torch.Generator().manual_seed(4)
    H, W, levels, r = 16, 16, 4, 1
    K = (2 * r + 1) ** 2
    valid = torch.rand(1, 1, H, W, generator=g) > 0.3
    valid[..., :4, :4] = False  # one fully empty 4×4 block
    ell = torch.where(valid, torch.full((1, 1, H, W), 0.7), torch.full((1, 1, H, W), 1e3))
    pyr = LogDepthPyramid(ell, valid, levels, r)
    for v, m in zip(pyr.values, pyr.masks, strict=True):  # holes do not pull pooled values to 0
        torch.testing.assert_close(v[m > 0], torch.full_like(v[m > 0], 0.7))
    assert pyr.masks[2][0, 0, 0, 0] == 0 and pyr.masks[3][0, 0, 0, 0] == 1
    ys, xs = torch.meshgrid(torch.arange(H), torch.arange(W), indexing="ij")
    out = pyr(torch.stack([xs, ys])[None].float(), torch.full((1, 1, H, W), 0.2))
    c = r * (2 * r + 1) + r
    torch.testing.assert_close(out[0, K + c], valid[0, 0].float())  # level-0 mask = validity
    torch.testing.assert_close(out[0, c], torch.where(valid[0, 0], 0.5, 0.0))  # 0 at holes
    for lvl in range(levels):  # every value seen through a (partially) valid window is 0.7 − 0.2
        val, msk = out[0, 2 * lvl * K : (2 * lvl + 1) * K], out[0, (2 * lvl + 1) * K : (2 * lvl + 2) * K]
        sel = msk > 1e-3
        assert sel.any()
        torch.testing.assert_close(val[sel], torch.full_like(val[sel], 0.5), atol=1e-4, rtol=0)
        assert (val[~sel] == 0).all()


# --------------------------------------------------------------------------------------------------
# model.py


def _inputs(H: int, W: int, B: int = 2, seed: int = 5):
    g = torch.Generator().manual_seed(seed)
    ref_frames = torch.rand(1, 3, H, W, generator=g)
    ref_depth = 1.0 + 3 * torch.rand(1, H, W, generator=g)
    frames = torch.rand(B, 3, H, W, generator=g)
    depth = 1.0 + 3 * torch.rand(B, H, W, generator=g)
    ys, xs = torch.meshgrid(torch.arange(H) + 0.5, torch.arange(W) + 0.5, indexing="ij")
    init_xy = torch.stack([xs, ys], -1) + 3 * torch.randn(B, H, W, 2, generator=g)
    return ref_frames, ref_depth, frames, depth, init_xy


def _initial_depth(init_xy, depth, ref_depth):
    """Target depth of the pixel containing the initial track where it is inside, else D_q(x_q)."""
    xy, d, dq = init_xy.numpy(), depth.numpy(), ref_depth.numpy()[0]
    B, H, W = d.shape
    out = np.empty((B, H, W), np.float32)
    for b in range(B):
        for i in range(H):
            for j in range(W):
                x, y = xy[b, i, j]
                inside = 0 <= x < W and 0 <= y < H
                out[b, i, j] = d[b, int(np.floor(y)), int(np.floor(x))] if inside else dq[i, j]
    return torch.from_numpy(out)


@pytest.mark.parametrize("variant", VARIANTS)
def test_fresh_model_returns_initial_tracks_reference_depth(variant):
    """The paper's depth initialisation (depth_init="reference"): d_t = D_q(x_q) exactly."""
    model = _tiny(variant, depth_init="reference")
    H, W, B = 32, 40, 2
    ref_frames, ref_depth, frames, depth, init_xy = _inputs(H, W, B)
    with torch.no_grad():
        ref = model.encode_reference(ref_frames, ref_depth)
        o = model(ref, torch.zeros(B, dtype=torch.long), frames, depth, init_xy, iters=2)[-1]
    assert torch.equal(o["xy"], init_xy)
    torch.testing.assert_close(o["depth"], ref_depth.expand(B, H, W), rtol=1e-5, atol=0)


@pytest.mark.parametrize("variant", VARIANTS)
def test_fresh_model_returns_initial_tracks(variant):
    model = _tiny(variant)
    H, W, B = 32, 40, 2
    ref_frames, ref_depth, frames, depth, init_xy = _inputs(H, W, B)
    with torch.no_grad():
        ref = model.encode_reference(ref_frames, ref_depth)
        outs = model(ref, torch.zeros(B, dtype=torch.long), frames, depth, init_xy, iters=3, all_iters=True)
    assert len(outs) == 3
    for o in outs:
        assert o["xy"].shape == (B, H, W, 2)
        assert o["depth"].shape == o["logd"].shape == o["vis_logit"].shape == (B, H, W)
        assert torch.equal(o["xy"], init_xy)  # d_t = init exactly: the heads' last layers are zero
        # Default depth_init="target": the target depth read at the track (D_q(x_q) where it left the frame).
        torch.testing.assert_close(o["depth"], _initial_depth(init_xy, depth, ref_depth), rtol=1e-5, atol=0)
        assert torch.equal(o["vis_logit"], torch.full((B, H, W), model.cfg.vis_init))
    with torch.no_grad():
        assert len(model(ref, torch.zeros(B, dtype=torch.long), frames, depth, init_xy, iters=2)) == 1


@pytest.mark.parametrize("variant", VARIANTS)
def test_model_size_check_and_gradients(variant):
    model = _tiny(variant).train()
    ref_frames, ref_depth, frames, depth, init_xy = _inputs(36, 40, B=1)
    ref = model.encode_reference(ref_frames[..., :32, :], ref_depth[..., :32, :])
    with pytest.raises(ValueError, match="multiple of 8"):
        model(ref, torch.zeros(1, dtype=torch.long), frames, depth, init_xy, iters=1)
    sl = (..., slice(0, 32), slice(None))
    outs = model(ref, torch.zeros(1, dtype=torch.long), frames[sl], depth[sl], init_xy[:, :32], iters=2)
    o = outs[-1]
    target = init_xy[:, :32] + 1.0
    loss = (o["xy"] - target).abs().mean() + o["logd"].mean() + o["vis_logit"].mean()
    loss.backward()
    for head in [model.flow_head, model.vis_head] + ([] if model.depth is None else [model.depth.head]):
        assert head.c2.weight.grad is not None and head.c2.weight.grad.abs().sum() > 0


def test_too_small_frames_raise_value_error():
    model = _tiny(corr_levels=4)  # the 1/8 map needs at least 2^3 cells per side
    ref_frames, ref_depth, frames, depth, init_xy = _inputs(48, 64, B=1)
    with torch.no_grad():
        ref = model.encode_reference(ref_frames, ref_depth)
        with pytest.raises(ValueError, match="too small"):
            model(ref, torch.zeros(1, dtype=torch.long), frames, depth, init_xy, iters=1)


def test_config_from_dict():
    cfg = D3DPTConfig.from_dict({**TINY, "variant": "rgbd_raft"})
    assert cfg.variant == "rgbd_raft" and cfg.widths == (8, 8, 16)
    assert D3DPTConfig.from_dict(json.loads(json.dumps(cfg.to_dict()))) == cfg
    with pytest.raises(ValueError, match="unknown D3D-PT config keys: bogus"):
        D3DPTConfig.from_dict({"bogus": 1, "iters": 2})
    with pytest.raises(ValueError, match="variant"):
        D3DPTConfig(variant="raft")


# --------------------------------------------------------------------------------------------------
# weights.py


def test_weights_round_trip(tmp_path):
    model = _perturb_heads(_tiny("rgbd_raft"))
    st, js = save_weights(model, tmp_path / "w" / "net", meta={"note": "test"})
    assert st.name == "net.safetensors" and js.name == "net.json"
    loaded = load_weights(tmp_path / "w" / "net.safetensors")
    assert loaded.cfg == model.cfg and not loaded.training
    args = _inputs(32, 32, B=1)
    with torch.no_grad():
        outs = []
        for m in (model, loaded):
            ref = m.encode_reference(args[0], args[1])
            outs.append(m(ref, torch.zeros(1, dtype=torch.long), *args[2:], iters=2)[-1])
    assert not torch.equal(outs[0]["xy"], args[4])  # the perturbed heads move the tracks
    for k in outs[0]:
        assert torch.equal(outs[0][k], outs[1][k]), k


def _expect_input_error(path, match: str) -> None:
    with pytest.raises(InputError, match=match) as e:
        load_weights(path)
    assert "\n" not in str(e.value)


def test_weights_strict_errors(tmp_path):
    from safetensors.torch import load_file, save_file

    model = _tiny()
    st, js = save_weights(model, tmp_path / "net")
    good = load_file(str(st))

    js.rename(tmp_path / "moved.json")
    _expect_input_error(tmp_path / "net", "weights not found: .*net.json")
    (tmp_path / "moved.json").rename(js)
    load_weights(tmp_path / "net")  # intact again

    key = "flow_head.c2.weight"
    save_file({k: v for k, v in good.items() if k != key}, str(st))
    _expect_input_error(st, f"missing {key}")
    save_file({**good, "extra.bias": torch.zeros(3)}, str(st))
    _expect_input_error(st, "unexpected extra.bias")
    save_file({**good, key: torch.zeros(2, 3)}, str(st))
    _expect_input_error(st, rf"{key} has shape \(2, 3\)")
    st.write_bytes(np.random.default_rng(0).bytes(300))
    _expect_input_error(st, "not a readable safetensors file")
    save_file(good, str(st))

    doc = json.loads(js.read_text())
    js.write_text(json.dumps({**doc, "format": "something-else"}))
    _expect_input_error(js, "not a gsdit-d3dpt config")
    js.write_text(json.dumps([1, 2]))
    _expect_input_error(js, "not a gsdit-d3dpt config")
    js.write_text("{not json")
    _expect_input_error(js, "not a readable JSON config")
    js.write_text(json.dumps({**doc, "config": {**doc["config"], "bogus": 1}}))
    _expect_input_error(js, "bad config")
    js.write_text(json.dumps(doc))
    assert load_weights(js).cfg == model.cfg


# --------------------------------------------------------------------------------------------------
# init.py


def test_lk_grid_tracks_recovers_translation():
    H, W, T, q, d = 64, 64, 4, 1, (3, 2)
    frames = _translated_video(H, W, T, q, d)
    sp = lk_grid_tracks(frames, q, stride=4)
    N = sp.query_xy.shape[0]
    assert sp.xy.shape == (T, N, 2) and sp.alive.shape == (T, N) and sp.query_frame == q
    assert np.all((sp.query_xy - 0.5) % 1 == 0)  # pixel centres
    np.testing.assert_array_equal(sp.xy[q], sp.query_xy)
    steps = np.arange(T) - q
    true = sp.query_xy[None] + steps[:, None, None] * np.array(d, np.float32)  # [T, N, 2]
    margin = 10  # well inside every frame along the whole track
    interior = ((true >= margin) & (true < np.array([W, H]) - margin)).all(axis=(0, 2))
    assert interior.sum() >= 40
    assert sp.alive[:, interior].all()
    assert np.abs(sp.xy[:, interior] - true[:, interior]).max() < 0.1
    outside = ((true < 0) | (true >= np.array([W, H]))).any(-1)  # [T, N]
    assert outside.sum() >= 20
    assert not sp.alive[outside].any()


def test_nearest_dense_brute_force():
    rng = np.random.default_rng(6)
    H, W, N, t = 13, 17, 9, 1
    flat = rng.choice(H * W, N, replace=False)
    qxy = np.stack([flat % W + 0.5, flat // W + 0.5], -1).astype(np.float32)
    disp = rng.normal(0, 3, (2, N, 2)).astype(np.float32)
    alive = np.ones((2, N), bool)
    alive[t, [1, 4, 7]] = False
    sp = SparseGridTracks(query_xy=qxy, xy=qxy[None] + disp, alive=alive, query_frame=0)
    got = nearest_dense(sp, t, H, W)
    assert got.shape == (H, W, 2)
    grid = _grid(H, W)
    live = np.flatnonzero(alive[t])
    dist = np.linalg.norm(grid[:, :, None] - qxy[live][None, None], axis=-1)  # [H, W, n]
    nearest = np.isclose(dist, dist.min(-1, keepdims=True))  # ties: any nearest track will do
    match = np.isclose(got[:, :, None] - grid[:, :, None], disp[t, live][None, None], atol=1e-5).all(-1)
    assert (match & nearest).any(-1).all()
    np.testing.assert_array_equal(got[flat // W, flat % W][live], (qxy + disp[t])[live])
    sp.alive[t] = False  # no live track: every pixel stays put
    np.testing.assert_array_equal(nearest_dense(sp, t, H, W), grid)


# --------------------------------------------------------------------------------------------------
# predictor.py


@pytest.fixture(scope="module")
def video():
    T, H, W, q = 5, 44, 60, 2
    frames = _translated_video(H, W, T, q, (2, 1))
    depth = (1.5 + np.random.default_rng(7).random((T, H, W))).astype(np.float32)
    depth[q, :3, :5] = 0.0  # holes in the query depth
    K = np.array([[50.0, 0, W / 2], [0, 50.0, H / 2], [0, 0, 1]])
    return frames, depth, K, q


@pytest.mark.parametrize("variant", VARIANTS)
def test_predictor_tracks(video, variant):
    frames, depth, K, q = video
    T, H, W = frames.shape[:3]
    # Four correlation levels need 64 px: the predictor pads 44x60 beyond the next multiple of 8.
    pred = D3DPTPredictor(_tiny(variant, corr_levels=4), device="cpu", batch_size=3, iters=2)
    tr = pred.track(frames, depth, K, query_frame=q)
    assert tr.shape == (T, H, W) and tr.query_frame == q
    assert tr.xy.dtype == np.float32 and tr.depth.dtype == np.float32 and tr.visible.dtype == bool
    np.testing.assert_array_equal(tr.xy[q], _grid(H, W))
    assert tr.visible[q].all()
    np.testing.assert_array_equal(tr.depth[q], depth[q])
    # An untrained network returns its initialisation: the nearest-track LK init, and as depth the target
    # depth of the pixel the track lands in (depth_init="target").
    sparse = lk_grid_tracks(frames, q, stride=4)
    for t in range(T):
        np.testing.assert_allclose(tr.xy[t], nearest_dense(sparse, t, H, W), atol=1e-4)
    inside = (tr.xy[..., 0] >= 0) & (tr.xy[..., 0] < W) & (tr.xy[..., 1] >= 0) & (tr.xy[..., 1] < H)
    for t in range(T):
        if t == q:
            continue
        j = np.clip(np.floor(tr.xy[t, ..., 0]).astype(int), 0, W - 1)
        i = np.clip(np.floor(tr.xy[t, ..., 1]).astype(int), 0, H - 1)
        np.testing.assert_allclose(tr.depth[t][inside[t]], depth[t][i, j][inside[t]], rtol=1e-5)
    np.testing.assert_array_equal(tr.visible, inside)  # vis_init > 0: visible wherever inside the frame


def test_predictor_streams_batches_and_checks_inputs(video):
    frames, depth, K, q = video
    T, H, W = frames.shape[:3]
    pred = D3DPTPredictor(_perturb_heads(_tiny()), device="cpu", batch_size=2, iters=1)
    batches = list(pred.iter_track(frames, depth, K, query_frame=q))
    assert batches[0][0] == [q]
    assert all(1 <= len(b[0]) <= 2 for b in batches[1:])
    assert sorted(t for b in batches[1:] for t in b[0]) == [t for t in range(T) if t != q]
    for ts, xy, d, vis in batches:
        assert xy.shape == (len(ts), H, W, 2) and d.shape == vis.shape == (len(ts), H, W)
        assert np.isfinite(xy).all() and np.isfinite(d).all()
    sparse = lk_grid_tracks(frames, q, stride=4)
    init = {t: nearest_dense(sparse, t, H, W) for t in range(T)}
    moved = max(np.abs(b[1] - np.stack([init[t] for t in b[0]])).max() for b in batches[1:])
    assert moved > 0.01  # the perturbed heads refine the initial tracks
    with pytest.raises(InputError, match="frames must be uint8"):
        pred.track(frames.astype(np.float32) / 255, depth, K)
    with pytest.raises(InputError, match="depth must be"):
        pred.track(frames, depth[:, :-1], K)
    with pytest.raises(InputError, match="query_frame"):
        next(pred.iter_track(frames, depth, K, query_frame=T))
    with pytest.raises(InputError, match="K must be"):
        pred.track(frames, depth, np.eye(4))
