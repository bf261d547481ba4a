"""Reliability of ``gsdit eval``: bad input to the tracking and novel-view benchmarks is refused in one
line (exit 2) before any evaluation runs and before anything is written, and a TAP-Vid pickle never runs
the code it may carry.

Each docstring says whether the case was a defect before this suite ("(defect before)") or already
answered cleanly ("(clean before)").
"""

from __future__ import annotations

import collections
import io
import os
import pickle
import subprocess

import numpy as np
import pytest
from cli_run import run
from harness import assert_refused
from PIL import Image

from gsdit.errors import InputError
from gsdit.eval.datasets import iter_tapvid_pickle, load_tapvid3d_npz
from gsdit.eval.novel_view import eval_novel_view
from gsdit.eval.safe_pickle import load_tapvid_pickle
from gsdit.eval.tracking_runner import eval_tracking

SMALL = ["--videos", "1", "--frames", "3", "--size", "32", "--queries", "20"]


def _video(T: int = 3, n: int = 4, seed: int = 0) -> dict:
    rng = np.random.default_rng(seed)
    return {
        "video": (rng.random((T, 16, 20, 3)) * 255).astype(np.uint8),
        "points": rng.uniform(0.1, 0.9, (n, T, 2)).astype(np.float32),
        "occluded": np.zeros((n, T), bool),
    }


def _dump(path, obj, protocol=pickle.DEFAULT_PROTOCOL):
    with open(path, "wb") as f:
        pickle.dump(obj, f, protocol=protocol)
    return path


class _Call:
    """Pickles as ``func(*args)``: what a malicious file makes the loader call."""

    def __init__(self, func, *args):
        self.func, self.args = func, args

    def __reduce__(self):
        return self.func, self.args


def _payloads(marker):
    m = str(marker)
    return {
        "os.system": _Call(os.system, f"touch {m}"),
        "builtins.eval": _Call(eval, f"open({m!r}, 'w').write('pwned')"),
        "builtins.exec": _Call(exec, f"open({m!r}, 'w').write('pwned')"),
        "subprocess.Popen": _Call(subprocess.Popen, ["touch", m]),
        "builtins.open": _Call(open, m, "w"),
    }


# --- code execution through a TAP-Vid pickle ---------------------------------------------------------------


@pytest.mark.parametrize(
    "name", ["os.system", "builtins.eval", "builtins.exec", "subprocess.Popen", "builtins.open"]
)
def test_pickle_payload_never_runs_from_the_cli(tmp_path, capsys, name):
    """A pickled payload (os.system / eval / exec / subprocess / open) ran on load (defect before)."""
    marker = tmp_path / "marker"
    evil = _dump(tmp_path / "evil.pkl", {"v0": dict(_video(), video=_payloads(marker)[name])})
    line = assert_refused(
        ["eval", "tracking", "--method", "init", "--data", "tapvid", evil], tmp_path, capsys, "evil.pkl"
    )
    assert not marker.exists() and "refused" in line


@pytest.mark.parametrize("protocol", [0, 2, 3, 4, 5])
def test_pickle_payload_never_runs_through_the_api(tmp_path, protocol):
    """The same payloads at the top level of a pickle, every protocol, through the Python API (defect
    before)."""
    marker = tmp_path / "marker"
    for name, payload in _payloads(marker).items():
        path = _dump(tmp_path / "evil.pkl", payload, protocol)
        with pytest.raises(InputError, match=r"evil\.pkl: refused") as err:
            load_tapvid_pickle(path)
        assert "\n" not in str(err.value) and name.split(".")[-1] in str(err.value)
        assert not marker.exists(), name


def test_pickle_array_subclass_and_foreign_callables_refused(tmp_path):
    """NumPy names outside plain arrays (a masked-array subclass, numpy.load, _codecs with a non-latin1
    codec) are refused too (defect before)."""
    masked = np.ma.masked_array(np.zeros(3), mask=[0, 1, 0])
    for obj in (
        masked,
        _Call(np.load, str(tmp_path / "x.npy")),
        _Call(__import__("_codecs").encode, "x", "rot13"),
    ):
        path = _dump(tmp_path / "odd.pkl", {"v": obj}, protocol=2)
        with pytest.raises(InputError, match=r"odd\.pkl: refused"):
            load_tapvid_pickle(path)


@pytest.mark.parametrize("protocol", [2, 3, 4, 5])
def test_pickle_genuine_tapvid_file_still_loads(tmp_path, protocol):
    """A real TAP-Vid-shaped pickle (dict of videos of NumPy arrays, OrderedDict, NumPy scalars, JPEG
    frames as bytes) loads under every protocol (clean before)."""
    jpegs = []
    for frame in _video()["video"]:
        b = io.BytesIO()
        Image.fromarray(frame).save(b, format="JPEG")
        jpegs.append(b.getvalue())
    data = collections.OrderedDict(
        bear=_video(seed=1),
        kinetics=dict(_video(seed=2), video=jpegs, fps=np.float64(25.0), id=np.str_("abc")),
        objects=dict(_video(seed=3), video=np.array(jpegs, dtype=object)),
    )
    path = _dump(tmp_path / "davis.pkl", data, protocol)
    back = load_tapvid_pickle(path)
    np.testing.assert_array_equal(back["bear"]["video"], data["bear"]["video"])
    assert back["kinetics"]["fps"] == 25.0 and back["kinetics"]["video"] == jpegs
    samples = list(iter_tapvid_pickle(path, query_mode="first", resolution=None))
    assert [s["name"] for s in samples] == ["bear", "kinetics", "objects"]


def test_pickle_genuine_file_evaluates_from_the_cli(tmp_path, capsys):
    """The CLI still evaluates a genuine TAP-Vid pickle and writes its report (clean before)."""
    path = _dump(tmp_path / "davis.pkl", {"bear": _video()}, protocol=4)
    code, out, err = run(
        ["eval", "tracking", "--method", "init", "--data", "tapvid", path, "--json", tmp_path / "r.json"],
        capsys,
    )
    assert code == 0, err
    assert (tmp_path / "r.json").is_file() and (tmp_path / "r.png").is_file()


def _tapvid3d_arrays(T: int = 3, n: int = 4) -> dict:
    rng = np.random.default_rng(0)
    jpegs = []
    for frame in _video(T)["video"]:
        b = io.BytesIO()
        Image.fromarray(frame).save(b, format="JPEG")
        jpegs.append(b.getvalue())
    return {
        "images_jpeg_bytes": np.array(jpegs),
        "tracks_XYZ": rng.uniform(1, 2, (T, n, 3)),
        "visibility": np.ones((T, n), bool),
        "queries_xyt": np.concatenate([rng.uniform(2, 14, (n, 2)), np.zeros((n, 1))], -1),
        "fx_fy_cx_cy": np.array([20.0, 20.0, 10.0, 8.0]),
    }


def test_pickle_payload_in_a_tapvid3d_npz_never_runs(tmp_path):
    """An object array in a TAPVid-3D npz read with allow_pickle=True went through NumPy's plain
    pickle.load, running what it named (defect before); a genuine object array of JPEG bytes still
    loads."""
    marker = tmp_path / "marker"
    arrays = _tapvid3d_arrays()
    for name, payload in _payloads(marker).items():
        evil = np.empty(len(arrays["images_jpeg_bytes"]), dtype=object)
        evil[0] = payload
        np.savez(tmp_path / "evil.npz", **dict(arrays, images_jpeg_bytes=evil))
        with pytest.raises(InputError, match=r"evil\.npz \(key 'images_jpeg_bytes'\): refused"):
            load_tapvid3d_npz(tmp_path / "evil.npz", allow_pickle=True)
        assert not marker.exists(), name
    good = np.array(list(arrays["images_jpeg_bytes"]), dtype=object)
    np.savez(tmp_path / "good.npz", **dict(arrays, images_jpeg_bytes=good))
    assert load_tapvid3d_npz(tmp_path / "good.npz", allow_pickle=True).frames.shape == (3, 16, 20, 3)


def test_data_tapvid3d_object_array_without_allow_pickle(tmp_path, capsys):
    """A TAPVid-3D npz with an extra object-array key crashed with a ValueError traceback; one with
    object-array frames was refused only inside the progress display (defect before)."""
    arrays = _tapvid3d_arrays()
    np.savez(tmp_path / "extra.npz", **arrays, notes=np.array([{"a": 1}], dtype=object))
    argv = ["eval", "tracking", "-m", "init", "--data", "tapvid3d"]
    assert_refused([*argv, tmp_path / "extra.npz"], tmp_path, capsys, "extra.npz", "notes", "allow_pickle")
    (tmp_path / "extra.npz").unlink()
    frames = np.array(list(arrays["images_jpeg_bytes"]), dtype=object)
    np.savez(tmp_path / "obj.npz", **dict(arrays, images_jpeg_bytes=frames))
    assert_refused([*argv, tmp_path / "obj.npz"], tmp_path, capsys, "obj.npz", "allow_pickle")


# --- tapvid / tapvid3d files -------------------------------------------------------------------------------


def test_data_tapvid_missing_file(tmp_path, capsys):
    """A TAP-Vid pickle that does not exist (clean before)."""
    assert_refused(
        ["eval", "tracking", "-m", "init", "--data", "tapvid", tmp_path / "none.pkl"],
        tmp_path,
        capsys,
        "none.pkl",
    )


def test_data_tapvid_not_a_dict(tmp_path, capsys):
    """A pickle holding neither a dict nor a list of videos: refused only after the progress display had
    started, two stderr lines (defect before)."""
    path = _dump(tmp_path / "int.pkl", 42)
    assert_refused(
        ["eval", "tracking", "-m", "init", "--data", "tapvid", path], tmp_path, capsys, "int.pkl", "dict"
    )


def test_data_tapvid_video_not_a_dict(tmp_path, capsys):
    """A list of videos whose entries are not {'video', 'points', 'occluded'} dicts: refused inside the
    progress display (defect before)."""
    path = _dump(tmp_path / "list.pkl", [1, 2])
    assert_refused(["eval", "tracking", "-m", "init", "--data", "tapvid", path], tmp_path, capsys, "list.pkl")


def test_data_tapvid_truncated(tmp_path, capsys):
    """A truncated pickle: refused inside the progress display (defect before)."""
    good = pickle.dumps({"v": _video()}, protocol=4)
    (tmp_path / "cut.pkl").write_bytes(good[: len(good) // 2])
    assert_refused(
        ["eval", "tracking", "-m", "init", "--data", "tapvid", tmp_path / "cut.pkl"],
        tmp_path,
        capsys,
        "cut.pkl",
    )


def test_data_tapvid_garbage(tmp_path, capsys):
    """A file that is not a pickle at all: refused inside the progress display (defect before)."""
    (tmp_path / "junk.pkl").write_bytes(b"\x00\x01 not a pickle")
    assert_refused(
        ["eval", "tracking", "-m", "init", "--data", "tapvid", tmp_path / "junk.pkl"],
        tmp_path,
        capsys,
        "junk.pkl",
    )


def test_data_tapvid_a_folder(tmp_path, capsys):
    """--data tapvid given a folder instead of a pickle: refused inside the progress display (defect
    before)."""
    (tmp_path / "d").mkdir()
    assert_refused(
        ["eval", "tracking", "-m", "init", "--data", "tapvid", tmp_path / "d"], tmp_path, capsys, "d"
    )


def test_data_tapvid_needs_path(tmp_path, capsys):
    """--data tapvid without PATH (clean before)."""
    assert_refused(["eval", "tracking", "-m", "init", "--data", "tapvid"], tmp_path, capsys, "needs PATH")


def test_data_tapvid3d_folder_without_npz(tmp_path, capsys):
    """--data tapvid3d on a folder holding no npz file: refused inside the progress display (defect
    before)."""
    assert_refused(
        ["eval", "tracking", "-m", "init", "--data", "tapvid3d", tmp_path], tmp_path, capsys, "npz"
    )


def test_data_unknown(tmp_path, capsys):
    """An unknown --data (clean before)."""
    assert_refused(["eval", "tracking", "-m", "init", "--data", "kinetics"], tmp_path, capsys, "--data")
    assert_refused(["eval", "novel-view", "--data", "kinetics"], tmp_path, capsys, "--data")


def test_data_rgbd_missing_folder(tmp_path, capsys):
    """--data rgbd on a folder that does not exist (clean before)."""
    assert_refused(
        ["eval", "tracking", "-m", "init", "--data", "rgbd", tmp_path / "no"], tmp_path, capsys, "no"
    )


def test_data_rgbd_empty_folder(tmp_path, capsys):
    """--data rgbd on a folder without a recording: tracking refused it only inside the progress display
    (defect before); novel view (clean before)."""
    (tmp_path / "rec").mkdir()
    for cmd in (["tracking", "-m", "init"], ["novel-view"]):
        assert_refused(["eval", *cmd, "--data", "rgbd", tmp_path / "rec"], tmp_path, capsys, "rec", "frames")


def test_data_synth_with_path(tmp_path, capsys):
    """--data synth given a PATH (clean before)."""
    assert_refused(
        ["eval", "tracking", "-m", "init", "--data", "synth", tmp_path], tmp_path, capsys, "no PATH"
    )


# --- numeric options -------------------------------------------------------------------------------------


@pytest.mark.parametrize("frames", ["-2", "0", "1"])
def test_option_tracking_frames(tmp_path, capsys, frames):
    """--frames -2 / 0 crashed with a traceback, --frames 1 ran a meaningless benchmark (defect before)."""
    assert_refused(
        ["eval", "tracking", "-m", "init", "--data", "synth", "--frames", frames],
        tmp_path,
        capsys,
        "--frames",
    )


@pytest.mark.parametrize("size", ["-5", "0", "8"])
def test_option_tracking_size(tmp_path, capsys, size):
    """--size below 16 px for synthetic tracking crashed with a traceback (defect before)."""
    assert_refused(
        ["eval", "tracking", "-m", "init", "--data", "synth", "--size", size], tmp_path, capsys, "--size"
    )


@pytest.mark.parametrize("cmd", [["tracking", "-m", "init", "--data", "synth"], ["novel-view"]])
def test_option_synth_size_too_large(tmp_path, capsys, cmd):
    """--size 100000 rendered until memory ran out (defect before)."""
    assert_refused(["eval", *cmd, "--size", "100000"], tmp_path, capsys, "--size", "pixels")


def test_option_tracking_queries_zero(tmp_path, capsys):
    """--queries 0 silently became the default 1024 (defect before)."""
    assert_refused(
        ["eval", "tracking", "-m", "init", "--data", "synth", "--queries", "0"], tmp_path, capsys, "--queries"
    )


def test_option_tracking_queries_negative(tmp_path, capsys):
    """--queries -3 (clean before)."""
    assert_refused(
        ["eval", "tracking", "-m", "init", "--data", "synth", "--queries", "-3"],
        tmp_path,
        capsys,
        "--queries",
    )


@pytest.mark.parametrize("data", ["synth", "rgbd"])
def test_option_tracking_videos(tmp_path, capsys, data):
    """--videos 0 / -1 (rgbd: -1 dropped the last clip, 0 read the recording before failing) (defect
    before for rgbd)."""
    for n in ("0", "-1"):
        assert_refused(
            ["eval", "tracking", "-m", "init", "--data", data, "--videos", n], tmp_path, capsys, "--videos"
        )


def test_option_tracking_scaling(tmp_path, capsys):
    """An unknown --scaling (clean before)."""
    assert_refused(
        ["eval", "tracking", "-m", "init", "--data", "synth", "--scaling", "bogus"],
        tmp_path,
        capsys,
        "--scaling",
    )


def test_option_tracking_method_unknown(tmp_path, capsys):
    """An unknown --method (clean before)."""
    assert_refused(
        ["eval", "tracking", "-m", "raft", "--data", "synth"], tmp_path, capsys, "--method", "raft"
    )


def test_option_tracking_weights_missing(tmp_path, capsys):
    """--weights that do not exist were found missing only after the first video was rendered (defect
    before)."""
    assert_refused(
        ["eval", "tracking", "-m", "d3dpt", "--data", "synth", "--weights", tmp_path / "none"],
        tmp_path,
        capsys,
        "--weights",
        "none",
    )


def test_option_tracking_default_weights_missing(tmp_path, capsys, monkeypatch):
    """d3dpt without shipped weights was refused only after the first video was rendered, inside the
    progress display (defect before)."""
    monkeypatch.setenv("GSDIT_WEIGHTS", str(tmp_path / "no-weights"))
    argv = ["eval", "tracking", "-m", "d3dpt", "--data", "synth"]
    assert_refused(argv, tmp_path, capsys, "needs trained weights")


def test_option_tracking_weights_for_a_baseline(tmp_path, capsys):
    """--weights with a method that takes none (clean before)."""
    assert_refused(
        ["eval", "tracking", "-m", "dis", "--data", "synth", "--weights", tmp_path],
        tmp_path,
        capsys,
        "--weights",
    )


@pytest.mark.parametrize(
    "argv, needle",
    [
        (["--frames", "0"], "--frames"),  # silently became 24
        (["--frames", "-2"], "--frames"),
        (["--size", "0"], "--size"),
        (["--videos", "0"], "--videos"),
        (["--backend", "vulkan"], "--backend"),  # after the first scene was rendered
        (["--degrees", "nan"], "--degrees"),
        (["--field", "mesh"], "--field"),
        (["--field", "tracks", "--tracks", "raft"], "--tracks"),
        (["--data", "rgbd", "--stride", "0", "."], "--stride"),
        (["--data", "rgbd", "--frames", "0", "."], "--frames"),
    ],
)
def test_option_novel_view(tmp_path, capsys, argv, needle):
    """Novel-view options: --frames 0 silently became 24, --frames -2 / --size 0 were refused without naming
    the flag, --backend failed only after a scene was rendered, --degrees nan and rgbd --frames 0 were not
    checked (defect before); --videos / --field / --tracks / --stride (clean before)."""
    assert_refused(["eval", "novel-view", *argv], tmp_path, capsys, needle)


# --- output locations ---------------------------------------------------------------------------------------


def test_output_json_under_a_file(tmp_path, capsys):
    """--json below a regular file failed only after the whole evaluation (defect before)."""
    (tmp_path / "file").write_text("x")
    for cmd in (["tracking", "-m", "init", "--data", "synth", *SMALL], ["novel-view", "--videos", "1"]):
        assert_refused(
            ["eval", *cmd, "--json", tmp_path / "file" / "r.json"], tmp_path, capsys, "--json", "file"
        )


def test_output_json_is_a_folder(tmp_path, capsys):
    """--json naming an existing folder failed only after the evaluation (defect before)."""
    (tmp_path / "out").mkdir()
    assert_refused(
        ["eval", "tracking", "-m", "init", "--data", "synth", *SMALL, "--json", tmp_path / "out"],
        tmp_path,
        capsys,
        "--json",
        "folder",
    )


def test_output_json_with_png_suffix(tmp_path, capsys):
    """--json r.png: the plot (the JSON's name with .png) overwrote the JSON just written (defect before)."""
    assert_refused(
        ["eval", "tracking", "-m", "init", "--data", "synth", *SMALL, "--json", tmp_path / "r.png"],
        tmp_path,
        capsys,
        "same file",
    )


def test_output_plot_under_a_file_or_bad_suffix(tmp_path, capsys):
    """--plot below a regular file, or with a suffix matplotlib cannot write, failed after the evaluation
    (and after the JSON was written) (defect before)."""
    (tmp_path / "file").write_text("x")
    base = ["eval", "tracking", "-m", "init", "--data", "synth", *SMALL, "--json", tmp_path / "r.json"]
    assert_refused([*base, "--plot", tmp_path / "file" / "p.png"], tmp_path, capsys, "--plot")
    assert_refused([*base, "--plot", tmp_path / "p.txt"], tmp_path, capsys, "--plot", "suffix")
    assert_refused(["eval", "novel-view", "--plot", tmp_path / "p.json"], tmp_path, capsys, "--plot")


def test_output_json_read_only_folder(tmp_path, capsys):
    """--json in a folder without write permission failed after the evaluation (defect before); skipped
    where the user can write there anyway (root)."""
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        if os.access(ro, os.W_OK):
            pytest.skip("this user can write to a read-only folder (root)")
        assert_refused(
            ["eval", "tracking", "-m", "init", "--data", "synth", *SMALL, "--json", ro / "r.json"],
            tmp_path,
            capsys,
            "--json",
            "not writable",
        )
    finally:
        ro.chmod(0o700)


# --- Python API ------------------------------------------------------------------------------------------


def test_api_tracking_checks_before_work():
    """eval_tracking refuses bad frames / size / videos / weights before rendering anything (defect
    before)."""
    for kwargs, needle in [
        ({"frames": 0}, "--frames"),
        ({"size": 4}, "--size"),
        ({"num_videos": -1}, "--videos"),
        ({"num_queries": 0}, "--queries"),
        ({"scaling": "local_neighborhood"}, "--scaling"),
    ]:
        with pytest.raises(InputError, match=needle):
            eval_tracking("init", "synth", **kwargs)
    with pytest.raises(InputError, match="--weights"):
        eval_tracking("d3dpt", "synth", weights="/nonexistent/w")
    with pytest.raises(InputError, match="--videos"):
        eval_tracking("init", "rgbd", num_videos=-1)


def test_api_novel_view_checks_before_work():
    """eval_novel_view refuses an unknown tracks method or backend before rendering (defect before)."""
    with pytest.raises(InputError, match="--tracks"):
        eval_novel_view(field="tracks", tracks_method="raft")
    with pytest.raises(InputError, match="--backend"):
        eval_novel_view(backend="vulkan")
