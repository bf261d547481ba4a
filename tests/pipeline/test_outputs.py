"""Output folders that never lose a user's file (gsdit.pipeline.outputs)."""

import json
import os
import subprocess
import sys

import pytest

from gsdit.errors import InputError
from gsdit.io.atomic import temp_prefix
from gsdit.pipeline.outputs import (
    MANIFEST,
    check_output_dir,
    foreign_files,
    manifest_files,
    output_dir,
)


def _write(out_dir, overwrite=False, files=("a.txt", "cam/b.txt")):
    with output_dir(out_dir, overwrite) as tmp:
        for f in files:
            (tmp / f).parent.mkdir(parents=True, exist_ok=True)
            (tmp / f).write_text(f"new {f}")
        (tmp / MANIFEST).write_text(json.dumps({"tool": "gsdit", "files": [*files, MANIFEST]}))


def test_new_folder_appears_whole(tmp_path):
    _write(tmp_path / "o")
    assert manifest_files(tmp_path / "o") == {"a.txt", "cam/b.txt", MANIFEST}
    assert foreign_files(tmp_path / "o") == []
    assert [p.name for p in tmp_path.iterdir()] == ["o"]


def test_gsdit_folder_is_replaced_whole(tmp_path):
    _write(tmp_path / "o", files=("old.txt",))
    _write(tmp_path / "o")
    assert not (tmp_path / "o" / "old.txt").exists()
    assert (tmp_path / "o" / "a.txt").read_text() == "new a.txt"


def test_user_file_refused_then_kept_with_overwrite(tmp_path):
    _write(tmp_path / "o", files=("old.txt", "a.txt"))
    (tmp_path / "o" / "mine.txt").write_text("mine")
    with pytest.raises(InputError, match="mine.txt"):
        check_output_dir(tmp_path / "o", overwrite=False)
    check_output_dir(tmp_path / "o", overwrite=True)
    _write(tmp_path / "o", overwrite=True)
    assert (tmp_path / "o" / "mine.txt").read_text() == "mine"
    assert (tmp_path / "o" / "a.txt").read_text() == "new a.txt"
    assert not (tmp_path / "o" / "old.txt").exists()  # gsdit's own, of the earlier run


def test_user_file_with_a_gsdit_name_is_never_replaced(tmp_path):
    out = tmp_path / "o"
    out.mkdir()
    (out / "a.txt").write_text("mine")
    with pytest.raises(InputError, match="a.txt"):
        _write(out, overwrite=True)
    assert (out / "a.txt").read_text() == "mine"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["o"]


def test_legacy_manifest_lists_its_cameras(tmp_path):
    out = tmp_path / "o"
    (out / "left").mkdir(parents=True)
    (out / "left" / "guidance.mp4").write_bytes(b"x")
    (out / "input.mp4").write_bytes(b"x")
    (out / MANIFEST).write_text(json.dumps({"tool": "gsdit", "cameras": [{"folder": "left"}]}))
    assert foreign_files(out) == []
    (out / "left" / "notes.md").write_text("mine")
    assert foreign_files(out) == ["left/notes.md"]


def test_inputs_inside_the_output_are_refused(tmp_path):
    (tmp_path / "in").mkdir()
    (tmp_path / "in" / "v.mp4").write_bytes(b"x")
    with pytest.raises(InputError, match="contains the input"):
        check_output_dir(tmp_path, overwrite=True, inputs=[tmp_path / "in" / "v.mp4"])
    with pytest.raises(InputError, match="inside the input folder"):
        check_output_dir(tmp_path / "in" / "out", overwrite=True, inputs=[tmp_path / "in"])
    check_output_dir(tmp_path / "out", overwrite=False, inputs=[tmp_path / "in"])


def test_failed_block_leaves_nothing(tmp_path):
    with pytest.raises(RuntimeError), output_dir(tmp_path / "o") as tmp:
        (tmp / "a").write_text("x")
        raise RuntimeError
    assert not any(tmp_path.iterdir())


def test_leftovers_of_a_killed_run_are_swept(tmp_path, monkeypatch):
    code = "import os; print(os.getpid())"
    dead = int(subprocess.run([sys.executable, "-c", code], capture_output=True, text=True).stdout)
    with monkeypatch.context() as m:
        m.setattr(os, "getpid", lambda: dead)
        stale = tmp_path / f"{temp_prefix('o')}abc.partial"
    live = tmp_path / f"{temp_prefix('o')}def.partial"  # this process: a run in progress
    other = tmp_path / f"{temp_prefix('x')}abc.partial"  # another output's
    for p in (stale, live, other):
        p.mkdir()
    _write(tmp_path / "o")
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(["o", live.name, other.name])
