"""Reliability of ``gsdit dit pairs`` and its library functions (:mod:`gsdit.dit.pairs`): every option,
clip folder, depth and tracks file and existing pair is checked before the first pair is written, and
refused in one line naming what is wrong.

Category ``pairs``. Each docstring says whether the case failed before this suite ("defect before") or was
already answered well ("clean before"); cases of options that did not exist before are "new".
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from harness import assert_refused

from gsdit.core.tracks import Tracks
from gsdit.dit.pairs import (
    ClipArrays,
    PairOptions,
    build_clip_pair,
    build_clip_pairs,
    build_synth_pairs,
    check_pairs_options,
)
from gsdit.errors import InputError
from gsdit.io.tracks import save_tracks
from gsdit.io.video import write_video

K32 = np.array([[28.0, 0, 16], [0, 28.0, 16], [0, 0, 1]])


def _clip(root: Path, name: str = "c", frames: int = 9, hw=(32, 32), depth=True) -> Path:
    """CLIPS/NAME/video.mp4 (+ depth.npy of shape ``depth`` when a tuple, the clip's when True)."""
    d = root / "clips" / name
    d.mkdir(parents=True)
    rng = np.random.default_rng(0)
    write_video(d / "video.mp4", rng.integers(0, 255, (frames, *hw, 3), dtype=np.uint8), fps=8)
    if depth:
        shape = (frames, *hw) if depth is True else depth
        np.save(d / "depth.npy", np.full(shape, 2.0, np.float32))
    return root / "clips"


def _pairs(tmp_path: Path, clips: Path, *args) -> list:
    return [
        "dit",
        "pairs",
        "--clips",
        clips,
        "--out",
        tmp_path / "pairs",
        "--frames",
        9,
        "--size",
        "32x32",
        *args,
    ]


def _offline(monkeypatch, cache: Path) -> None:
    import huggingface_hub.constants as hc

    monkeypatch.setenv("HF_HUB_OFFLINE", "1")
    monkeypatch.setattr(hc, "HF_HUB_OFFLINE", True)
    monkeypatch.setenv("HF_HOME", str(cache))
    monkeypatch.setattr(hc, "HF_HUB_CACHE", str(cache / "hub"))


BAD_PAIR_SHAPES = [
    (8, (64, 64), "--frames"),
    (0, (64, 64), "--frames"),
    (9, (30, 30), "--size"),
    (9, (8, 16), "--size"),
]


@pytest.mark.parametrize("frames, size, needle", BAD_PAIR_SHAPES)
def test_pairs_shape_training_refuses_is_refused_first(tmp_path, frames, size, needle):
    """``dit pairs --frames 8 --size 30x30`` rendered and wrote pairs that training then refused (defect
    before): check_pairs_options and both builders refuse them before anything is written."""
    with pytest.raises(InputError, match=needle):
        check_pairs_options(frames, size)
    with pytest.raises(InputError, match=needle):
        build_synth_pairs(tmp_path / "pairs", 1, frames=frames, height=size[0], width=size[1])
    clips = tmp_path / "clips" / "c"
    clips.mkdir(parents=True)
    write_video(clips / "video.mp4", np.zeros((9, 32, 32, 3), np.uint8), fps=8)
    np.save(clips / "depth.npy", np.ones((9, 32, 32), np.float32))
    with pytest.raises(InputError, match=needle):
        build_clip_pairs(
            tmp_path / "clips", tmp_path / "pairs", PairOptions(frames=frames, size=f"{size[0]}x{size[1]}")
        )
    assert not (tmp_path / "pairs").exists()


@pytest.mark.parametrize("frames, size, needle", BAD_PAIR_SHAPES[::2])
def test_pairs_cli_shape_refused_in_one_line(tmp_path, capsys, frames, size, needle):
    """The CLI prints its progress bar before the builder refuses: two lines on stderr (defect before)."""
    argv = ["dit", "pairs", "--out", tmp_path / "pairs", "--synth", "1", "--frames", frames]
    assert_refused(argv + ["--size", f"{size[0]}x{size[1]}"], tmp_path, capsys, needle)


def test_pairs_clip_own_size_checked_before_writing(tmp_path):
    """``size=None`` keeps each clip's size: a 24x40 clip is refused before its pair is written (defect
    before)."""
    clips = tmp_path / "clips" / "c"
    clips.mkdir(parents=True)
    write_video(clips / "video.mp4", np.zeros((9, 24, 40, 3), np.uint8), fps=8)
    np.save(clips / "depth.npy", np.ones((9, 24, 40), np.float32))
    with pytest.raises(InputError, match="--size"):
        build_clip_pairs(tmp_path / "clips", tmp_path / "pairs", PairOptions(frames=9, size=None))
    assert not (tmp_path / "pairs").exists()


def test_pairs_nothing_to_do(tmp_path, capsys):
    """Neither --synth nor --clips (clean before)."""
    assert_refused(["dit", "pairs", "--out", tmp_path / "pairs"], tmp_path, capsys, "--synth")


def test_pairs_short_clip_refused_before_any_pair(tmp_path, capsys):
    """Clip ``a`` fine, clip ``b`` 5 frames long: ``a``'s pair was written, then ``b`` refused (defect
    before); now every clip is read first and nothing is written."""
    _clip(tmp_path, "a")
    clips = _clip(tmp_path, "b", frames=5)
    assert_refused(_pairs(tmp_path, clips), tmp_path, capsys, "clip b", "5 frames", "--frames")


def test_pairs_clip_without_video(tmp_path, capsys):
    """A clip folder with neither video.mp4 nor frames/ (clean before)."""
    (tmp_path / "clips" / "empty").mkdir(parents=True)
    assert_refused(_pairs(tmp_path, tmp_path / "clips"), tmp_path, capsys, "empty", "video.mp4")


def test_pairs_missing_depth_offline(tmp_path, tmp_path_factory, capsys, monkeypatch):
    """A clip without depth.npz/npy and no hub: the default depth model is named with what to pass instead
    (clean before, as "needs depth.npz": clips without depth files now use the default model)."""
    _offline(monkeypatch, tmp_path_factory.mktemp("hf-cache"))
    clips = _clip(tmp_path, depth=False)
    line = assert_refused(_pairs(tmp_path, clips), tmp_path, capsys, "default depth model", "--depth DIR")
    assert "Depth-Anything-V2-Small-hf" in line


def test_pairs_depth_flag_given_a_file(tmp_path, capsys):
    """``--depth x.npy``: depth files go in each clip folder; the flag takes a depth model (new)."""
    clips = _clip(tmp_path, depth=False)
    np.save(tmp_path / "x.npy", np.ones((9, 32, 32), np.float32))
    argv = _pairs(tmp_path, clips, "--depth", tmp_path / "x.npy")
    assert_refused(argv, tmp_path, capsys, "--depth", "NAME/depth.npz")


@pytest.mark.parametrize("shape, needle", [((9, 32, 48), "shape"), ((5, 32, 32), "(5, 32, 32)")])
def test_pairs_depth_shape_mismatch(tmp_path, capsys, shape, needle):
    """depth.npy of another aspect or fewer frames than the clip: refused naming the clip and the file
    (clean before for a single clip; with several, the earlier pairs were written first: defect before)."""
    _clip(tmp_path, "a")
    clips = _clip(tmp_path, "b", depth=shape)
    assert_refused(_pairs(tmp_path, clips), tmp_path, capsys, "clip b", "depth.npy", needle)


def test_pairs_arrays_depth_shape_mismatch(tmp_path):
    """build_clip_pair on arrays whose depth is not the frames' shape (new API)."""
    frames = np.zeros((9, 32, 32, 3), np.uint8)
    bad = ClipArrays("c", frames, K32, depth=np.ones((9, 16, 32), np.float32))
    with pytest.raises(InputError, match=r"clip c: depth is \(9, 16, 32\)"):
        build_clip_pair(bad, tmp_path / "pairs", PairOptions(frames=9, size="32x32"))
    wrong_size = ClipArrays("c", np.zeros((9, 48, 32, 3), np.uint8), K32)
    with pytest.raises(InputError, match="--size asks for 32x32"):
        build_clip_pair(wrong_size, tmp_path / "pairs", PairOptions(frames=9, size="32x32"))
    assert not (tmp_path / "pairs").exists()


@pytest.mark.parametrize(
    "args, needle",
    [
        (["--references", "auto", "--field-from", "depth"], "--references"),
        (["--tracker", "raft"], "--tracker"),
        (["--references", "two"], "--references"),
        (["--sizing", "huge"], "--sizing"),
        (["--median-depth", "-1"], "--median-depth"),
    ],
)
def test_pairs_bad_field_options(tmp_path, capsys, args, needle):
    """Field options that cannot work, refused before any clip is read (new)."""
    assert_refused(_pairs(tmp_path, _clip(tmp_path), *args), tmp_path, capsys, needle)


def _tracks(T=9, H=32, W=32, query=0) -> Tracks:
    grid = np.stack(np.meshgrid(np.arange(W) + 0.5, np.arange(H) + 0.5), -1).astype(np.float32)
    return Tracks(
        xy=np.broadcast_to(grid, (T, H, W, 2)).copy(),
        depth=np.full((T, H, W), 2.0, np.float32),
        visible=np.ones((T, H, W), bool),
        query_frame=query,
        K=K32,
    )


@pytest.mark.parametrize(
    "tracks, needle", [(_tracks(H=16, W=16), "(9, 16, 16)"), (_tracks(query=3), "frame 3")]
)
def test_pairs_tracks_file_not_the_clips(tmp_path, capsys, tracks, needle):
    """NAME/tracks.npz of another size, or of another query frame than 0 (new)."""
    clips = _clip(tmp_path)
    save_tracks(tracks, clips / "c" / "tracks.npz")
    assert_refused(_pairs(tmp_path, clips), tmp_path, capsys, "clip c", "tracks.npz", needle)


def test_pairs_tracker_weights_missing(tmp_path, capsys, monkeypatch):
    """No D3D-PT weights (GSDIT_WEIGHTS points at an empty folder): refused before any pair (new)."""
    monkeypatch.setenv("GSDIT_WEIGHTS", str(tmp_path / "no-weights"))
    assert_refused(_pairs(tmp_path, _clip(tmp_path)), tmp_path, capsys, "d3dpt", "weights")


@pytest.mark.parametrize("record", [None, {"format": "gsdit-dit-pair", "options": {"frames": 9}}])
def test_pairs_existing_pair_of_other_options_untouched(tmp_path, capsys, record):
    """PAIRS/c exists from another run (a pair of the former format without pair.json, or of other options):
    it was kept as if finished (defect before); now refused, and left exactly as it was."""
    clips = _clip(tmp_path)
    old = tmp_path / "pairs" / "c"
    old.mkdir(parents=True)
    (old / "caption.txt").write_text("old\n")
    if record is not None:
        (old / "pair.json").write_text(json.dumps(record))
    assert_refused(_pairs(tmp_path, clips), tmp_path, capsys, "pairs/c", "not made with these options")
