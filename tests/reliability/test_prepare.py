"""Reliability of ``gsdit prepare`` (new in this version, so each case says "(new)"): bad input is refused
in one line with exit code 2 before Ray starts or anything is written (``harness.assert_refused``).

Categories: ``source`` (SOURCE missing, empty, an unreadable manifest or shard, duplicate names),
``address`` (unreachable or malformed ``--address``), ``output`` (``--out`` under a file, not writable, the
SOURCE itself), ``options`` (frames, sizes, ``--stage`` specs, models that are not there).
"""

from __future__ import annotations

import os
import socket
from pathlib import Path

import pytest
from harness import assert_refused


def _clip(root: Path, name: str = "a") -> Path:
    """A clip folder as discovery sees it (nothing here decodes it: every case fails before)."""
    (root / name).mkdir(parents=True, exist_ok=True)
    (root / name / "video.mp4").write_bytes(b"not decoded")
    (root / name / "depth.npy").write_bytes(b"not read")
    return root


def _closed_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _prepare(src, out, *extra):
    return ["prepare", src, "--out", out, "--frames", "9", "--size", "32x48", "--no-progress", *extra]


# ---------------------------------------------------------------------------------------------- source
def test_source_missing(tmp_path, capsys):
    """A SOURCE that does not exist (new)."""
    assert_refused(_prepare(tmp_path / "nope", tmp_path / "out"), tmp_path, capsys, "does not exist")


def test_source_without_clips(tmp_path, capsys):
    """A folder with no clip in it (new)."""
    (tmp_path / "src" / "sub").mkdir(parents=True)
    (tmp_path / "src" / "notes.txt").write_text("x")
    assert_refused(_prepare(tmp_path / "src", tmp_path / "out"), tmp_path, capsys, "holds no clips")


def test_source_glob_matches_nothing(tmp_path, capsys):
    """A glob that matches no file (new)."""
    assert_refused(_prepare(str(tmp_path / "*.mp4"), tmp_path / "out"), tmp_path, capsys, "no file matches")


def test_source_manifest_not_json(tmp_path, capsys):
    """A JSONL manifest with a broken line, named by number (new)."""
    (tmp_path / "m.jsonl").write_text('{"path": "a.mp4"}\n{"path": \n')
    assert_refused(_prepare(tmp_path / "m.jsonl", tmp_path / "out"), tmp_path, capsys, "line 2")


def test_source_manifest_csv_without_path(tmp_path, capsys):
    """A CSV manifest whose header has no path column (new)."""
    (tmp_path / "m.csv").write_text("video,caption\na.mp4,x\n")
    assert_refused(_prepare(tmp_path / "m.csv", tmp_path / "out"), tmp_path, capsys, "'path' column")


def test_source_shard_not_a_tar(tmp_path, capsys):
    """A .tar shard that is not a tar file (new)."""
    (tmp_path / "s.tar").write_bytes(b"garbage" * 100)
    assert_refused(_prepare(tmp_path / "s.tar", tmp_path / "out"), tmp_path, capsys, "cannot read shard")


def test_source_duplicate_names(tmp_path, capsys):
    """Two clips that would write the same pair folder (new)."""
    src = _clip(tmp_path / "src", "x")
    (src / "x.mp4").write_bytes(b"x")
    assert_refused(_prepare(src, tmp_path / "out"), tmp_path, capsys, "two clips named 'x'")


def test_source_manifest_name_with_a_path(tmp_path, capsys):
    """A manifest name that would leave --out (new)."""
    (tmp_path / "m.jsonl").write_text('{"path": "a.mp4", "name": "../evil"}\n')
    assert_refused(_prepare(tmp_path / "m.jsonl", tmp_path / "out"), tmp_path, capsys, "plain name")


# ---------------------------------------------------------------------------------------------- address
@pytest.mark.parametrize("form", ["ray://127.0.0.1:{port}", "127.0.0.1:{port}"])
def test_address_unreachable(tmp_path, capsys, form):
    """--address where no Ray listens: one line at once, not Ray's minute of retries (new)."""
    address = form.format(port=_closed_port())
    argv = _prepare(_clip(tmp_path / "src"), tmp_path / "out", "--address", address)
    assert_refused(argv, tmp_path, capsys, address, "cannot reach")


def test_address_malformed(tmp_path, capsys):
    """--address that is neither auto nor HOST:PORT (new)."""
    argv = _prepare(_clip(tmp_path / "src"), tmp_path / "out", "--address", "headnode")
    assert_refused(argv, tmp_path, capsys, "--address", "HOST:PORT")


# ---------------------------------------------------------------------------------------------- output
def test_output_under_a_file(tmp_path, capsys):
    """--out below a regular file (new)."""
    (tmp_path / "f").write_text("x")
    assert_refused(
        _prepare(_clip(tmp_path / "src"), tmp_path / "f" / "out"), tmp_path, capsys, "not a folder"
    )


def test_output_not_writable(tmp_path, capsys, monkeypatch):
    """--out in a folder that may not be written; root ignores modes: access() faked (new)."""
    src = _clip(tmp_path / "src")
    real = os.access
    monkeypatch.setattr(os, "access", lambda p, m: False if Path(p) == tmp_path else real(p, m))
    assert_refused(_prepare(src, tmp_path / "out"), tmp_path, capsys, "not writable")


def test_output_is_the_source(tmp_path, capsys):
    """--out naming the SOURCE folder, whose clip folders the pairs would mix with (new)."""
    src = _clip(tmp_path / "src")
    assert_refused(_prepare(src, src), tmp_path, capsys, "SOURCE itself")


# ---------------------------------------------------------------------------------------------- options
@pytest.mark.parametrize(
    "extra, needle",
    [
        (["--frames", "10"], "--frames"),
        (["--size", "30x48"], "--size"),
        (["--crf", "60"], "--crf"),
        (["--stage", "track:gpus=-1"], "--stage track"),
        (["--stage", "track:speed=2"], "unknown key"),
        (["--stage", "paint:cpus=1"], "stage must be one of"),
        (["--stage", "render:batch=2"], "batch is for the model stages"),
        (["--num-cpus", "0"], "--num-cpus"),
        (["--weights", "/nonexistent/w.safetensors"], "--weights"),
        (["--references", "3"], "multi-reference pairs are made by gsdit dit pairs"),
        (["--depth", "a/b", "--depth-model", "c/d"], "former name of --depth"),
        (["--tracker", "dis", "--init-stride", "2"], "--tracker d3dpt"),
    ],
)
def test_options_refused(tmp_path, capsys, extra, needle):
    """Options training or Ray would refuse, found before any work (new)."""
    argv = _prepare(_clip(tmp_path / "src"), tmp_path / "out", *extra)  # a repeated option: the last wins
    assert_refused(argv, tmp_path, capsys, needle)


def test_options_depth_model_missing(tmp_path, capsys):
    """A clip without depth file and a depth model that cannot load (offline): named up front (new)."""
    src = tmp_path / "src"
    _clip(src)
    (src / "a" / "depth.npy").unlink()
    argv = _prepare(src, tmp_path / "out", "--depth", str(tmp_path / "no-model"))
    assert_refused(argv, tmp_path, capsys, "--depth", "1 clip(s) have no depth file")


def test_options_cache_without_model(tmp_path, capsys):
    """--cache without --cache-model (the encoders): refused before the pairs are made (new)."""
    argv = _prepare(_clip(tmp_path / "src"), tmp_path / "out", "--cache", str(tmp_path / "cache"))
    assert_refused(argv, tmp_path, capsys, "--cache-model")
