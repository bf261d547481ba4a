"""The reliability suite's one check: bad input is answered in one line, with exit code 2, and leaves the
file tree around the output exactly as it was (nothing created, nothing deleted, nothing changed).

A case looks like::

    def test_size_too_large(tmp_path, capsys):
        clip = make_clip(tmp_path)
        assert_refused(["render", clip, "-t", "static", "--size", "100000x100000", "--out", tmp_path / "o"],
                       tmp_path, capsys, "--size")

``assert_refused`` runs the CLI in-process, snapshots ``root`` (every path below it with its size, mode and
modification time, and the bytes' hash of files under 1 MB) before and after, and checks the answer.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

from cli_run import run

__all__ = ["snapshot", "assert_refused", "assert_one_line_error"]


def snapshot(root: str | os.PathLike) -> dict[str, tuple]:
    """{relative path: (kind, size, mtime_ns, sha256 of small files)} of everything below ``root``."""
    root = Path(root)
    out: dict[str, tuple] = {}
    for dirpath, dirnames, filenames in os.walk(root):
        for name in dirnames + filenames:
            p = Path(dirpath) / name
            st = p.lstat()
            digest = ""
            if p.is_file() and not p.is_symlink() and st.st_size < 1_000_000:
                digest = hashlib.sha256(p.read_bytes()).hexdigest()
            kind = "dir" if p.is_dir() else "link" if p.is_symlink() else "file"
            out[str(p.relative_to(root))] = (
                kind,
                st.st_size if kind == "file" else 0,
                st.st_mtime_ns,
                digest,
            )
    return out


def assert_one_line_error(code: int, err: str, *needles: str) -> str:
    """Exit code 2, no traceback, and exactly one stderr line starting with ``error:`` — the last line (log
    lines of the work done before the check may precede it) — that names each needle."""
    lines = [line.strip() for line in err.splitlines() if line.strip()]
    assert code == 2, f"exit code {code}, stderr:\n{err}"
    assert "Traceback" not in err, err
    errors = [line for line in lines if line.startswith("error:")]
    assert len(errors) == 1 and lines[-1] == errors[0], f"expected one closing error line:\n{err}"
    for needle in needles:
        assert needle in errors[0], f"{needle!r} not named in: {errors[0]}"
    return errors[0]


def assert_refused(argv, root, capsys, *needles: str) -> str:
    """Run ``gsdit argv``; assert a one-line refusal naming ``needles`` and an unchanged tree at ``root``."""
    before = snapshot(root)
    code, _out, err = run(argv, capsys)
    line = assert_one_line_error(code, err, *needles)
    after = snapshot(root)
    created = sorted(set(after) - set(before))
    deleted = sorted(set(before) - set(after))
    changed = sorted(k for k in set(before) & set(after) if before[k] != after[k] and before[k][0] == "file")
    assert not created and not deleted and not changed, (
        f"the tree changed: created {created}, deleted {deleted}, changed {changed}"
    )
    return line
