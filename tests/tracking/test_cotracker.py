"""CoTracker3 as a sparse source of the D3D-PT initialisation: checkpoints, coordinates, grid tracks.

Agreement with the official co-tracker code (same weights, same outputs) was checked outside the suite,
since that code is not a dependency; these tests build tiny random networks.
"""

from __future__ import annotations

import numpy as np
import pytest
import torch
from safetensors.torch import save_file

from gsdit.errors import InputError
from gsdit.tracking.cotracker import (
    CoTracker3Config,
    CoTracker3Offline,
    CoTracker3Online,
    cotracker_grid_tracks,
    from_model_xy,
    load_cotracker3,
    resize_video,
    to_model_xy,
)
from gsdit.tracking.init import SparseGridTracks, lk_grid_tracks, nearest_dense

TINY = CoTracker3Config(
    window_len=8,
    model_resolution=(32, 48),
    latent_dim=16,
    hidden_size=32,
    num_heads=2,
    head_dim=16,
    time_depth=2,
    space_depth=1,
    num_virtual_tracks=4,
    corr_radius=1,
    corr_levels=2,
    corr_hidden=16,
    corr_dim=8,
)


@pytest.fixture(autouse=True)
def _one_thread():
    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)


def _tiny(cls=CoTracker3Offline, seed: int = 0, **kw) -> CoTracker3Offline | CoTracker3Online:
    """A tiny network with weights large enough that the tracks move and the scores vary."""
    torch.manual_seed(seed)
    model = cls(CoTracker3Config(**{**TINY.__dict__, **kw})).eval()
    g = torch.Generator().manual_seed(seed + 1)
    with torch.no_grad():
        for p in model.parameters():
            p.copy_(torch.randn(p.shape, generator=g) * (0.3 if p.ndim > 1 else 0.1))
    return model


def _video(T: int, seed: int = 0, hw: tuple[int, int] = (32, 48)) -> torch.Tensor:  # [1, T, 3, h, w]
    return torch.rand(1, T, 3, *hw, generator=torch.Generator().manual_seed(seed)) * 255


def _queries(N: int, T: int, seed: int = 0, hw: tuple[int, int] = (32, 48)) -> torch.Tensor:  # [1, N, 3]
    g = torch.Generator().manual_seed(seed)
    t = torch.randint(0, T, (1, N, 1), generator=g).float()
    xy = torch.rand(1, N, 2, generator=g) * torch.tensor([hw[1] - 1.0, hw[0] - 1.0])
    return torch.cat([t, xy], dim=-1)


def _frames(T: int = 6, H: int = 20, W: int = 30, seed: int = 0) -> np.ndarray:  # [T, H, W, 3] uint8
    return np.random.default_rng(seed).integers(0, 256, (T, H, W, 3), dtype=np.uint8)


# ---------------------------------------------------------------------------------------------------
# checkpoints


@pytest.mark.parametrize("cls", [CoTracker3Offline, CoTracker3Online])
def test_checkpoint_round_trip(tmp_path, cls):
    model = _tiny(cls)
    video, queries = _video(10), _queries(5, 6)
    with torch.no_grad():
        expected = model(video, queries, iters=2)
    assert (expected[0] - queries[:, None, :, 1:]).abs().max() > 0.1  # the tracks do move
    state = model.state_dict()
    files = {
        "raw.pth": state,
        "wrapped.pth": {"model": {"module." + k: v for k, v in state.items()}, "step": torch.tensor(3)},
    }
    for name, obj in files.items():
        torch.save(obj, tmp_path / name)
    save_file({k: v.contiguous() for k, v in state.items()}, str(tmp_path / "st.safetensors"))
    variant = "online" if cls is CoTracker3Online else "offline"
    for name in [*files, "st.safetensors"]:
        loaded = load_cotracker3(tmp_path / name, device="cpu", variant=variant, config=model.config)
        assert type(loaded) is cls and not loaded.training
        with torch.no_grad():
            got = loaded(video, queries, iters=2)
        for a, b in zip(expected, got, strict=True):
            torch.testing.assert_close(a, b, rtol=0, atol=1e-6)


def test_variant_and_window_from_file(tmp_path):
    # the released sizes (config=None): window length from the file's time embedding, variant from its name
    state = CoTracker3Online().state_dict()  # window 16, as in scaled_online.pth
    assert state["time_emb"].shape == (1, 16, 1110) and state["corr_mlp.fc1.weight"].shape == (384, 7**4)
    save_file(state, str(tmp_path / "scaled_online.safetensors"))
    m = load_cotracker3(tmp_path / "scaled_online.safetensors", device="cpu")
    assert type(m) is CoTracker3Online and m.config.window_len == 16
    (tmp_path / "weights.safetensors").write_bytes((tmp_path / "scaled_online.safetensors").read_bytes())
    m = load_cotracker3(tmp_path / "weights.safetensors", device="cpu")
    assert type(m) is CoTracker3Offline and m.config.window_len == 16
    assert CoTracker3Offline().config.window_len == 60 and m.model_resolution == (384, 512)


def _error(path, **kw) -> str:
    with pytest.raises(InputError) as e:
        load_cotracker3(path, device="cpu", **kw)
    msg = str(e.value)
    assert "\n" not in msg, msg
    return msg


def test_strict_loading_errors(tmp_path):
    model = _tiny()
    state = model.state_dict()
    cases = {
        "missing": ({k: v for k, v in state.items() if k != "updateformer.flow_head.bias"}, "flow_head.bias"),
        "unexpected": ({**state, "head.extra": torch.zeros(2)}, "'head.extra'"),
        "shape": ({**state, "corr_mlp.fc2.weight": torch.zeros(3, 3)}, "'corr_mlp.fc2.weight' is (3, 3)"),
    }
    for name, (sd, key) in cases.items():
        p = tmp_path / f"{name}.pth"
        torch.save(sd, p)
        msg = _error(p, config=TINY)
        assert str(p) in msg and key in msg, msg
    # a tiny file against the released sizes
    torch.save(state, tmp_path / "tiny.pth")
    msg = _error(tmp_path / "tiny.pth")
    assert "tiny.pth" in msg and "shape of 'time_emb' is (1, 8, 102), expected (1, 8, 1110)" in msg, msg
    # not a file, not a checkpoint, not a state dict, unknown variant
    assert "not found" in _error(tmp_path / "nope.pth") and "nope.pth" in _error(tmp_path / "nope.pth")
    (tmp_path / "junk.pth").write_bytes(b"not a checkpoint at all")
    assert "junk.pth: not a readable PyTorch checkpoint" in _error(tmp_path / "junk.pth")
    (tmp_path / "junk.safetensors").write_bytes(b"\x00" * 16)
    assert "junk.safetensors: not a readable safetensors file" in _error(tmp_path / "junk.safetensors")
    torch.save({"model": {"a": 1}}, tmp_path / "dict.pth")
    assert "not a state dict" in _error(tmp_path / "dict.pth")
    assert "variant must be one of offline, online, got 'bidirectional'" in _error(
        tmp_path / "tiny.pth", variant="bidirectional"
    )


# ---------------------------------------------------------------------------------------------------
# coordinates


def test_coordinate_conversion_hand_values():
    # a 101-wide, 51-high image resized to 512x384: first/middle/last pixel centres map to 0, 255.5, 511
    # (x) and 0, 191.5, 383 (y) in the model's integer-centred coordinates
    xy = np.array([[0.5, 0.5], [50.5, 25.5], [100.5, 50.5], [0.0, 0.0]])
    expected = np.array([[0.0, 0.0], [255.5, 191.5], [511.0, 383.0], [-511 / 200, -383 / 100]])
    np.testing.assert_allclose(to_model_xy(xy, (51, 101), (384, 512)), expected, atol=1e-12)
    np.testing.assert_allclose(from_model_xy(expected, (51, 101), (384, 512)), xy, atol=1e-12)
    # same size: a shift of half a pixel only
    np.testing.assert_allclose(to_model_xy(xy, (384, 512), (384, 512)), xy - 0.5)
    with pytest.raises(InputError, match="at least 2 px"):
        to_model_xy(xy, (1, 10), (384, 512))


@pytest.mark.parametrize("model_hw", [(16, 40), (24, 64)])  # downsampling and upsampling
def test_resize_agrees_with_the_conversion(model_hw):
    # a ramp whose value is the column (row) index of each pixel, i.e. x − ½ (y − ½) at pixel centres;
    # bilinear resizing reproduces linear functions exactly, so the value at model pixel (k, l) is the
    # image coordinate of that model pixel minus ½, which from_model_xy must give
    H, W = 12, 50
    cols = np.broadcast_to(np.arange(W)[None, :], (H, W))
    rows = np.broadcast_to(np.arange(H)[:, None], (H, W))
    frames = np.stack([cols, rows, np.zeros((H, W))], -1)[None].astype(np.uint8)
    out = resize_video(frames, model_hw)[0, 0].numpy()  # [3, h, w]
    h, w = model_hw
    kk, ll = np.meshgrid(np.arange(w), np.arange(h))
    img = from_model_xy(np.stack([kk, ll], -1), (H, W), model_hw)
    np.testing.assert_allclose(out[0] + 0.5, img[..., 0], atol=1e-4)
    np.testing.assert_allclose(out[1] + 0.5, img[..., 1], atol=1e-4)


# ---------------------------------------------------------------------------------------------------
# the network's bookkeeping


# In float64, so that the comparisons are exact: in float32 the rounding differences of differently
# batched kernels grow over the iterations of these (chaotic) random networks.


def test_tracks_are_independent_without_track_attention():
    # without attention across tracks each query is tracked on its own: jointly == one at a time; this
    # holds the per-frame grouping of the query features and the batch layout to account
    model = _tiny(add_space_attn=False).double()
    video, queries = _video(7).double(), _queries(4, 7, seed=3).double()
    queries[0, :2, 0] = torch.tensor([0.0, 6.0])
    with torch.no_grad():
        joint = model(video, queries, iters=2)
        for n in range(4):
            alone = model(video, queries[:, n : n + 1], iters=2)
            for a, b in zip(joint, alone, strict=True):
                torch.testing.assert_close(a[:, :, n : n + 1], b, rtol=0, atol=1e-9)


@pytest.mark.parametrize("cls", [CoTracker3Offline, CoTracker3Online])
def test_batch_matches_single(cls):
    model = _tiny(cls).double()
    v = torch.cat([_video(11, seed=1), _video(11, seed=2)]).double()
    q = torch.cat([_queries(3, 9, seed=1), _queries(3, 9, seed=2)]).double()
    with torch.no_grad():
        both = model(v, q, iters=2)
        for b in range(2):
            one = model(v[b : b + 1], q[b : b + 1], iters=2)
            for x, y in zip(both, one, strict=True):
                torch.testing.assert_close(x[b : b + 1], y, rtol=0, atol=1e-9)


def test_time_embedding_is_resampled_for_other_lengths():
    model = _tiny()
    e = model.time_emb[0]  # [8, D]
    assert model._time_embedding(8, torch.float32).data_ptr() == model.time_emb.data_ptr()
    # 8 -> 16 frames, linear with half-pixel centres: frame j samples (j + 0.5) / 2 - 0.5 of the stored
    # frames, i.e. frame 0 -> 0 (clamped), 1 -> 0.25, 2 -> 0.75, 15 -> 7 (clamped)
    r = model._time_embedding(16, torch.float32)[0]
    torch.testing.assert_close(r[0], e[0])
    torch.testing.assert_close(r[1], 0.75 * e[0] + 0.25 * e[1])
    torch.testing.assert_close(r[2], 0.25 * e[0] + 0.75 * e[1])
    torch.testing.assert_close(r[15], e[7])


# ---------------------------------------------------------------------------------------------------
# grid tracks


@pytest.mark.parametrize("cls", [CoTracker3Offline, CoTracker3Online])
def test_grid_tracks_structure(cls):
    frames, q, stride = _frames(T=7), 3, 4
    sp = cotracker_grid_tracks(frames, q, stride, _tiny(cls), iters=2, chunk=7)
    lk = lk_grid_tracks(frames, q, stride=stride)
    assert isinstance(sp, SparseGridTracks) and sp.query_frame == q
    np.testing.assert_array_equal(sp.query_xy, lk.query_xy)  # the same grid as the LK source
    N = lk.query_xy.shape[0]
    assert sp.xy.shape == (7, N, 2) and sp.xy.dtype == np.float32 and np.isfinite(sp.xy).all()
    assert sp.alive.shape == (7, N) and sp.alive.dtype == bool
    np.testing.assert_array_equal(sp.xy[q], sp.query_xy)
    assert sp.alive[q].all() and not sp.alive.all()
    assert np.abs(sp.xy - sp.query_xy).max() > 0.1
    H, W = frames.shape[1:3]
    dense = nearest_dense(sp, 0, H, W)
    assert dense.shape == (H, W, 2)
    ys, xs = np.meshgrid(np.arange(H) + 0.5, np.arange(W) + 0.5, indexing="ij")
    np.testing.assert_array_equal(nearest_dense(sp, q, H, W), np.stack([xs, ys], -1))


def test_alive_threshold_and_inside():
    frames, q = _frames(T=5, seed=2), 1
    model = _tiny()
    everything = cotracker_grid_tracks(frames, q, 4, model, iters=2, threshold=-1.0)
    H, W = frames.shape[1:3]
    x, y = everything.xy[..., 0], everything.xy[..., 1]
    np.testing.assert_array_equal(everything.alive, (x >= 0) & (x < W) & (y >= 0) & (y < H))
    nothing = cotracker_grid_tracks(frames, q, 4, model, iters=2, threshold=1.0)
    assert nothing.alive[q].all() and not np.delete(nothing.alive, q, axis=0).any()
    np.testing.assert_array_equal(nothing.xy, everything.xy)


def test_chunking_without_track_attention_changes_nothing():
    frames = _frames(T=5, seed=4)
    model = _tiny(add_space_attn=False).double()
    one = cotracker_grid_tracks(frames, 2, 4, model, iters=2, chunk=10_000)
    many = cotracker_grid_tracks(frames, 2, 4, model, iters=2, chunk=4)
    np.testing.assert_allclose(one.xy, many.xy, rtol=0, atol=1e-5)
    np.testing.assert_array_equal(one.alive, many.alive)
    assert 0 < one.alive.mean() < 1


def test_online_tracks_backward_on_the_reversed_video():
    # frames before q come from tracking the reversed frames q..0: the same numbers as tracking the
    # reversed video forward from its frame T−1−q
    frames, q = _frames(T=7, seed=5), 4
    model = _tiny(CoTracker3Online)
    sp = cotracker_grid_tracks(frames, q, 4, model, iters=2)
    rev = cotracker_grid_tracks(frames[::-1], 6 - q, 4, model, iters=2)
    np.testing.assert_allclose(sp.xy[:q], rev.xy[::-1][:q], atol=1e-5)
    np.testing.assert_array_equal(sp.alive[:q], rev.alive[::-1][:q])


def test_grid_tracks_input_errors():
    model = _tiny()
    with pytest.raises(InputError, match=r"frames must be \[T, H, W, 3\] uint8"):
        cotracker_grid_tracks(_frames().astype(np.float32), 0, 4, model)
    with pytest.raises(InputError, match="query_frame 6 outside 0..5"):
        cotracker_grid_tracks(_frames(), 6, 4, model)
    with pytest.raises(InputError, match="stride, chunk and iters must be >= 1"):
        cotracker_grid_tracks(_frames(), 0, 0, model)
    with pytest.raises(InputError, match="model must be a CoTracker3 network"):
        cotracker_grid_tracks(_frames(), 0, 4, torch.nn.Linear(2, 2))


# --- wired into D3D-PT ------------------------------------------------------------------------------


def _untrained_d3dpt():
    from gsdit.tracking.model import D3DPT, D3DPTConfig

    torch.manual_seed(0)
    cfg = D3DPTConfig(feature_dim=16, context_dim=16, hidden_dim=16, motion_dim=24, widths=(8, 8, 16))
    return D3DPT(cfg)


def test_predictor_initialises_from_cotracker3_tracks():
    """With init='cotracker3' the refinement starts from CoTracker3's grid tracks: an untrained D3D-PT
    (zero-initialised heads) returns its initial tracks: their nearest-track interpolation."""
    from gsdit.tracking.predictor import D3DPTPredictor

    rng = np.random.default_rng(0)
    frames = rng.integers(0, 256, size=(4, 40, 56, 3), dtype=np.uint8)
    depth = np.full((4, 40, 56), 2.0, np.float32)
    K = np.array([[50.0, 0, 28], [0, 50.0, 20], [0, 0, 1]])
    ct = _tiny()
    pred = D3DPTPredictor(_untrained_d3dpt(), device="cpu", init="cotracker3", init_weights=ct)
    assert pred.init_stride == 8  # CoTracker3's default grid
    sparse = cotracker_grid_tracks(frames, 1, 8, ct)
    assert not sparse.alive.all() and sparse.alive.any()  # the scores decide, not every track lives
    tracks = pred.track(frames, depth, K, query_frame=1)
    for t in (0, 2, 3):
        np.testing.assert_allclose(tracks.xy[t], nearest_dense(sparse, t, 40, 56), atol=1e-4)
    lk = D3DPTPredictor(_untrained_d3dpt(), device="cpu").track(frames, depth, K, query_frame=1)
    assert not np.allclose(lk.xy[0], tracks.xy[0], atol=1e-2)  # the default LK start differs


def test_predictor_init_options_are_checked(tmp_path):
    from gsdit.tracking.predictor import D3DPTPredictor

    net = _untrained_d3dpt()
    with pytest.raises(InputError, match="init must be one of"):
        D3DPTPredictor(net, init="raft")
    with pytest.raises(InputError, match="init_weights"):
        D3DPTPredictor(net, init="cotracker3")
    with pytest.raises(InputError, match="init_weights"):
        D3DPTPredictor(net, init_weights=_tiny())
    with pytest.raises(InputError, match="init_stride"):
        D3DPTPredictor(net, init_stride=0)
    with pytest.raises(InputError, match="not found"):
        D3DPTPredictor(net, init="cotracker3", init_weights=tmp_path / "scaled_offline.pth")
