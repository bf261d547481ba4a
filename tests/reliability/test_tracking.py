"""Reliability of tracking (``gsdit.tracking``): track() inputs, D3D-PT weight files, tracker training.

API cases expect one :class:`InputError` naming the bad input; CLI cases (``gsdit track``, ``gsdit train
tracker``) expect one ``error:`` line, exit code 2 and an unchanged file tree (``harness.assert_refused``).
"""

from __future__ import annotations

import json
import logging
import shutil

import numpy as np
import pytest
import torch
from harness import assert_refused, snapshot
from safetensors.torch import load_file, save_file

from gsdit.errors import InputError
from gsdit.io.video import write_video
from gsdit.synth.dataset import write_dataset
from gsdit.tracking import track
from gsdit.tracking.predictor import D3DPTPredictor, default_weights
from gsdit.tracking.train import resolve_config, train_tracker
from gsdit.tracking.weights import load_weights, weight_paths

T, H, W = 3, 16, 24
K = np.array([[20.0, 0.0, W / 2], [0.0, 20.0, H / 2], [0.0, 0.0, 1.0]])


def _frames(t: int = T, h: int = H, w: int = W) -> np.ndarray:
    return np.random.default_rng(0).integers(0, 256, (t, h, w, 3), dtype=np.uint8)


def _depth(t: int = T, h: int = H, w: int = W) -> np.ndarray:
    return np.full((t, h, w), 2.0, np.float32)


@pytest.fixture(scope="module")
def clip(tmp_path_factory):
    """A 3-frame 24x16 video with a constant depth .npy."""
    d = tmp_path_factory.mktemp("track-clip")
    write_video(d / "clip.mp4", _frames().astype(np.float32) / 255.0, fps=8, crf=10)
    np.save(d / "depth.npy", _depth())
    return d


def _track_argv(clip, out, *extra):
    return ["track", clip / "clip.mp4", "--depth", clip / "depth.npy", "--out", out, "--no-vis", *extra]


# ----------------------------------------------------------------------------------------------------
# track() inputs
# ----------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("fx", [-20.0, 0.0])
@pytest.mark.parametrize("method", ["init", "dis"])
def test_intrinsics_non_positive_focal_length(fx, method):
    """K with fx <= 0 (defect before: tracks were returned, with a mirrored K)."""
    bad = K.copy()
    bad[0, 0] = fx
    with pytest.raises(InputError, match="focal"):
        track(_frames(), _depth(), bad, method=method)


def test_intrinsics_non_finite():
    """K with a NaN (clean before)."""
    bad = K.copy()
    bad[1, 2] = np.nan
    with pytest.raises(InputError, match="K"):
        track(_frames(), _depth(), bad, method="init")


def test_intrinsics_cli_negative_focal_length(clip, tmp_path, capsys):
    """gsdit track --intrinsics with fx < 0 (clean before: the intrinsics reader refuses it)."""
    k = tmp_path / "K.npy"
    bad = K.copy()
    bad[0, 0] = -20.0
    np.save(k, bad)
    line = assert_refused(
        _track_argv(clip, tmp_path / "o" / "tracks.npz", "-m", "dis", "--intrinsics", k), tmp_path, capsys
    )
    assert "K.npy" in line or "focal" in line or "fx" in line, line


@pytest.mark.parametrize("method", ["init", "dis", "d3dpt"])
def test_frames_empty_video(method):
    """A video of 0 frames (defect before: IndexError from init and dis, 'query_frame 0 outside 0..-1'
    from d3dpt)."""
    with pytest.raises(InputError, match="at least one frame"):
        track(_frames(t=0), _depth(t=0), K, method=method)


@pytest.mark.parametrize("hw", [(4, 4), (1, 1), (2, 9)])
def test_frames_tiny_dis(hw):
    """4x4 (or 1x1) frames with dis (defect before: an OpenCV error traceback)."""
    tr = track(_frames(h=hw[0], w=hw[1]), _depth(h=hw[0], w=hw[1]), K, method="dis")
    assert tr.shape == (T, *hw) and np.isfinite(tr.xy).all()


def test_frames_tiny_d3dpt():
    """4x4 frames with d3dpt (clean before: padded to the network's minimum size)."""
    tr = track(_frames(h=4, w=4), _depth(h=4, w=4), K, method="d3dpt")
    assert tr.shape == (T, 4, 4) and np.isfinite(tr.xy).all()


def test_depth_wrong_shape():
    """Depth of another shape than the frames (clean before)."""
    with pytest.raises(InputError, match="depth"):
        track(_frames(), _depth(w=W + 1), K, method="init")


def test_depth_strings():
    """Depth given as an array of strings (defect before: a ValueError traceback from numpy)."""
    with pytest.raises(InputError, match="depth"):
        track(_frames(), np.full((T, H, W), "x"), K, method="init")


def test_frames_float_video():
    """Float frames instead of uint8 (clean before)."""
    with pytest.raises(InputError, match="frames"):
        track(_frames().astype(np.float32), _depth(), K, method="dis")


def test_options_non_positive_iters():
    """D3D-PT with iters=0 (defect before: accepted, returning the initialisation unrefined)."""
    with pytest.raises(InputError, match="iters"):
        track(_frames(), _depth(), K, method="d3dpt", iters=0)


# ----------------------------------------------------------------------------------------------------
# Weight files
# ----------------------------------------------------------------------------------------------------
def _copy_weights(tmp_path, name="w"):
    st, js = weight_paths(default_weights())
    shutil.copy(st, tmp_path / f"{name}.safetensors")
    shutil.copy(js, tmp_path / f"{name}.json")
    return tmp_path / name


def test_weights_nan_tensor(tmp_path):
    """A weight file holding NaN (defect before: NaN tracks, then a blank render)."""
    w = _copy_weights(tmp_path, "nan")
    tensors = load_file(str(w.with_suffix(".safetensors")))
    k = next(iter(tensors))
    tensors[k] = tensors[k].clone()
    tensors[k].view(-1)[0] = float("nan")
    save_file(tensors, str(w.with_suffix(".safetensors")))
    with pytest.raises(InputError, match=r"nan\.safetensors.*non-finite"):
        load_weights(w)


def test_weights_cli_nan_tensor(clip, tmp_path, capsys):
    """gsdit track --weights with a NaN tensor (defect before: NaN tracks were written)."""
    w = _copy_weights(tmp_path, "nan")
    tensors = load_file(str(w.with_suffix(".safetensors")))
    k = next(iter(tensors))
    tensors[k] = torch.full_like(tensors[k], float("inf"))
    save_file(tensors, str(w.with_suffix(".safetensors")))
    argv = _track_argv(clip, tmp_path / "o" / "tracks.npz", "--weights", w.with_suffix(".safetensors"))
    assert_refused(argv, tmp_path, capsys, "nan.safetensors", "non-finite")


BAD_CONFIG = {
    "iters": -1,
    "feature_dim": 0,
    "corr_levels": 2.5,
    "hidden_dim": "64",
    "widths": [8, 8],
    "vis_init": None,
}


@pytest.mark.parametrize("key", list(BAD_CONFIG))
def test_weights_bad_config_value(tmp_path, key):
    """A weights JSON with iters -1 or another invalid network value (defect before: accepted, or a
    traceback from deep inside the network)."""
    w = _copy_weights(tmp_path)
    doc = json.loads(w.with_suffix(".json").read_text())
    doc["config"][key] = BAD_CONFIG[key]
    w.with_suffix(".json").write_text(json.dumps(doc))
    with pytest.raises(InputError, match=rf"w\.json: bad config: .*{key}"):
        load_weights(w)


def test_weights_cli_negative_iters(clip, tmp_path, capsys):
    """gsdit track --weights whose JSON says iters -1 (defect before: tracked, unrefined)."""
    w = _copy_weights(tmp_path)
    doc = json.loads(w.with_suffix(".json").read_text())
    doc["config"]["iters"] = -1
    w.with_suffix(".json").write_text(json.dumps(doc))
    assert_refused(
        _track_argv(clip, tmp_path / "o" / "tracks.npz", "--weights", w), tmp_path, capsys, "iters"
    )


def test_weights_unknown_config_key(tmp_path):
    """A weights JSON with an unknown key (clean before)."""
    w = _copy_weights(tmp_path)
    doc = json.loads(w.with_suffix(".json").read_text())
    doc["config"]["layers"] = 3
    w.with_suffix(".json").write_text(json.dumps(doc))
    with pytest.raises(InputError, match="layers"):
        load_weights(w)


def test_weights_truncated_file(tmp_path):
    """A truncated .safetensors (clean before)."""
    w = _copy_weights(tmp_path)
    st = w.with_suffix(".safetensors")
    st.write_bytes(st.read_bytes()[:1000])
    with pytest.raises(InputError, match="safetensors"):
        D3DPTPredictor.from_pretrained(w)


# ----------------------------------------------------------------------------------------------------
# Training
# ----------------------------------------------------------------------------------------------------
TINY = dict(feature_dim=16, context_dim=16, hidden_dim=16, motion_dim=24, widths=[8, 8, 16], corr_levels=2)
OPTS = dict(
    model=TINY, crop=[32, 32], crop_sizes=[32], targets=2, iters=2, steps=4, save_every=2,
    num_workers=0, threads=1, log_every=1,
)  # fmt: skip


@pytest.mark.parametrize(
    "key,value",
    [("steps", 0), ("steps", -5), ("lr", float("nan")), ("lr", 0.0), ("gamma", 2.0), ("targets", 1.5)],
)
def test_train_bad_config_value(tmp_path, key, value):
    """steps <= 0, a non-finite lr and other invalid training values (defect before: accepted, failing
    later or training nothing)."""
    with pytest.raises(InputError, match=key):
        resolve_config("cpu-small", {**OPTS, "data": str(tmp_path), "out": str(tmp_path / "run"), key: value})


def test_train_bad_model_value(tmp_path):
    """model={"iters": -1} (defect before: a traceback from the network)."""
    with pytest.raises(InputError, match="iters"):
        resolve_config("cpu-small", {**OPTS, "model": {**TINY, "iters": -1}})


@pytest.mark.parametrize("key, value", [("steps", "0"), ("steps", "-5"), ("steps", "abc"), ("lr", "NaN")])
def test_train_cli_bad_value_writes_nothing(tmp_path, capsys, key, value):
    """gsdit train tracker --set steps=-5 / steps=abc / lr=NaN (defect before: an untrained model saved as
    final, or a traceback after the run folder was created, leaving it unusable)."""
    argv = [
        "train",
        "tracker",
        "--data",
        tmp_path / "data",
        "--out",
        tmp_path / "run",
        "--set",
        f"{key}={value}",
    ]
    assert_refused(argv, tmp_path, capsys, key)


def test_train_unknown_option(tmp_path):
    """An unknown training option (clean before)."""
    with pytest.raises(InputError, match="learning_rate"):
        resolve_config("cpu-small", {"learning_rate": 1.0})


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """A 4-step run with checkpoints at steps 2 and 4 (and its dataset)."""
    root = tmp_path_factory.mktemp("rel-train")
    rep = write_dataset(root / "data", num=4, frames=5, height=48, width=48, workers=1)
    assert rep.written == 4
    cfg = resolve_config("cpu-small", {**OPTS, "data": str(root / "data"), "out": str(root / "run")})
    train_tracker(cfg, progress=False)
    return root


def _cli_train_argv(root, run):
    sets = [f"{k}={json.dumps(v)}" for k, v in OPTS.items()]
    return [
        "train",
        "tracker",
        "--data",
        root / "data",
        "--out",
        run,
        *[a for s in sets for a in ("--set", s)],
    ]


def _copy_run(trained, tmp_path):
    run = tmp_path / "run"
    shutil.copytree(trained / "run", run)
    doc = json.loads((run / "config.json").read_text())
    doc["out"] = str(run)
    (run / "config.json").write_text(json.dumps(doc))
    for p in ("final.safetensors", "final.json"):
        (run / p).unlink()
    return run


def test_resume_truncated_checkpoint_falls_back(trained, tmp_path, caplog):
    """A truncated newest checkpoint on resume (defect before: a safetensors traceback): the run
    resumes from the intact earlier one with a warning, and the broken one is kept aside."""
    run = _copy_run(trained, tmp_path)
    st = run / "checkpoints" / "step-0000004" / "model.safetensors"
    st.write_bytes(st.read_bytes()[:100])
    cfg = resolve_config("cpu-small", {**OPTS, "data": str(trained / "data"), "out": str(run)})
    with caplog.at_level(logging.WARNING, logger="gsdit.tracking.checkpoints"):
        train_tracker(cfg, progress=False)
    assert any("step-0000004" in r.getMessage() and "resuming from" in r.getMessage() for r in caplog.records)
    assert (run / "checkpoints" / "step-0000004.corrupt" / "model.safetensors").is_file()
    assert (run / "final.safetensors").is_file()
    model = load_weights(run / "final")
    assert all(torch.isfinite(v).all() for v in model.state_dict().values() if v.is_floating_point())


def test_resume_corrupt_optimizer_state_falls_back(trained, tmp_path):
    """A garbage optimizer.pt in the newest checkpoint (defect before: an unpickling traceback)."""
    run = _copy_run(trained, tmp_path)
    (run / "checkpoints" / "step-0000004" / "optimizer.pt").write_bytes(b"not a checkpoint")
    cfg = resolve_config("cpu-small", {**OPTS, "data": str(trained / "data"), "out": str(run)})
    train_tracker(cfg, progress=False)
    assert (run / "checkpoints" / "step-0000004.corrupt").is_dir()


def test_resume_no_intact_checkpoint(trained, tmp_path):
    """Every checkpoint corrupt (defect before: a traceback): one InputError naming the newest, and
    the run folder unchanged."""
    run = _copy_run(trained, tmp_path)
    for c in ("step-0000002", "step-0000004"):
        (run / "checkpoints" / c / "state.json").write_text("{")
    before = snapshot(run)
    cfg = resolve_config("cpu-small", {**OPTS, "data": str(trained / "data"), "out": str(run)})
    with pytest.raises(InputError, match="step-0000004.*no intact earlier"):
        train_tracker(cfg, progress=False)
    assert snapshot(run) == before


def test_resume_cli_no_intact_checkpoint(trained, tmp_path, capsys):
    """gsdit train tracker on a run whose checkpoints are all truncated (defect before: a traceback)."""
    run = _copy_run(trained, tmp_path)
    for c in ("step-0000002", "step-0000004"):
        st = run / "checkpoints" / c / "model.safetensors"
        st.write_bytes(st.read_bytes()[:64])
    assert_refused(_cli_train_argv(trained, run), tmp_path, capsys, "step-0000004")
