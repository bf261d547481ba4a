"""Atomic writes: every output file appears whole or not at all (DESIGN.md, file formats).

A write goes to a temporary entry beside the target, renamed onto the target only when complete:

- ``atomic_path(".../name.ext")`` writes ``.name.<pid>-<host>-<random>.partial.ext``;
- ``atomic_dir(".../name")`` writes ``.name.<pid>-<host>-<random>.partial/`` and, while swapping it in
  for an existing folder, moves the old one to ``.name.old`` for a moment.

An exception (KeyboardInterrupt included; see :mod:`gsdit.utils.signals` for SIGTERM/SIGHUP) removes the
temporary entry. A process killed outright (SIGKILL, power loss) cannot, so each write first sweeps the
leftovers of earlier writes **to the same target**: entries with exactly the target's temporary-name
pattern whose ``<host>`` is this machine's and whose ``<pid>`` is no longer running (a partial of a live
process is its work in progress and stays; so do entries of other machines sharing the folder, and
anything not named by this pattern). A leftover ``.name.old`` is removed when ``name`` exists (the swap
had finished) and moved back to ``name`` when it does not (the swap was cut between its two renames, and
``.name.old`` is the last complete version).

A write that fails for lack of room or permission (``OSError``: ENOSPC, EROFS, EACCES, ...) raises
:class:`~gsdit.errors.InputError` ``"cannot write PATH: REASON"`` and leaves nothing behind.
"""

from __future__ import annotations

import contextlib
import errno
import hashlib
import os
import re
import shutil
import socket
import tempfile
from collections.abc import Iterator
from pathlib import Path

from gsdit.errors import InputError
from gsdit.utils.signals import live_temporary

__all__ = [
    "atomic_path",
    "atomic_dir",
    "save_figure",
    "write_error",
    "WRITE_ERRNOS",
    "pid_alive",
    "temp_prefix",
    "sweep_leftovers",
    "recover_old",
]

WRITE_ERRNOS = frozenset(
    getattr(errno, name)
    for name in ("ENOSPC", "EDQUOT", "EROFS", "EACCES", "EPERM", "EFBIG", "EIO")
    if hasattr(errno, name)
)
"""errno values that mean "this output cannot be written here" (turned into InputError)."""


def _host_tag() -> str:
    return hashlib.sha1(socket.gethostname().encode()).hexdigest()[:8]


def temp_prefix(name: str) -> str:
    return f".{name}.{os.getpid()}-{_host_tag()}-"


def _tmp_pattern(name: str, suffix: str) -> re.Pattern:
    """Temporary names of writes to ``name``: groups pid, host."""
    return re.compile(rf"\.{re.escape(name)}\.(\d+)-([0-9a-f]{{8}})-[A-Za-z0-9_]+{re.escape(suffix)}")


def pid_alive(pid: int) -> bool:
    """Whether process ``pid`` runs on this machine (one we may not signal counts as running)."""
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    except OSError:
        return False
    return True


def sweep_leftovers(parent: Path, name: str, suffix: str) -> None:
    """Remove the temporary entries of earlier writes to ``parent/name`` whose process is gone."""
    if not parent.is_dir():
        return
    pattern, host = _tmp_pattern(name, suffix), _host_tag()
    try:
        entries = list(os.scandir(parent))
    except OSError:
        return
    for entry in entries:
        m = pattern.fullmatch(entry.name)
        if m is None or m.group(2) != host or pid_alive(int(m.group(1))):
            continue
        p = Path(entry.path)
        if p.is_dir() and not p.is_symlink():
            shutil.rmtree(p, ignore_errors=True)
        else:
            with contextlib.suppress(OSError):
                p.unlink()


def write_error(path: str | os.PathLike, e: OSError) -> InputError:
    """``InputError("cannot write PATH: REASON")`` for an OSError met while writing ``path``."""
    reason = e.strerror or (str(e).splitlines()[0] if str(e) else type(e).__name__)
    return InputError(f"cannot write {path}: {reason}")


def _is_write_error(e: BaseException) -> bool:
    return isinstance(e, OSError) and e.errno in WRITE_ERRNOS


def _make_parent(path: Path) -> None:
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except (FileExistsError, NotADirectoryError):
        raise InputError(f"cannot write {path}: a parent of it is a file, not a folder") from None
    except OSError as e:
        raise write_error(path, e) from None


def _umask_mode(directory: bool) -> int:
    """The mode a plain ``open``/``mkdir`` would give (mkstemp/mkdtemp use 0o600/0o700)."""
    mask = os.umask(0)
    os.umask(mask)
    return (0o777 if directory else 0o666) & ~mask


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it onto ``path`` only if the block succeeds.

    The temporary name keeps the suffix of ``path`` (writers such as ``np.savez`` or PyAV pick the
    format from it). Leftovers of killed writes to ``path`` are swept first (module docstring).
    """
    path = Path(path)
    _make_parent(path)
    suffix = f".partial{path.suffix}"
    sweep_leftovers(path.parent, path.stem, suffix)
    try:
        fd, tmp = tempfile.mkstemp(prefix=temp_prefix(path.stem), suffix=suffix, dir=path.parent)
    except OSError as e:
        raise write_error(path, e) from None
    os.close(fd)
    tmp = Path(tmp)
    try:
        with live_temporary(tmp):
            yield tmp
        if tmp.exists():
            os.chmod(tmp, _umask_mode(directory=False))
        os.replace(tmp, path)
    except BaseException as e:
        tmp.unlink(missing_ok=True)
        if _is_write_error(e):
            raise write_error(path, e) from None
        raise


def recover_old(path: Path, old: Path) -> None:
    """A ``.name.old`` left by a killed swap: drop it when ``path`` exists, else put it back."""
    if not old.exists():
        return
    if path.exists():
        shutil.rmtree(old, ignore_errors=True)
    else:
        os.replace(old, path)


@contextlib.contextmanager
def atomic_dir(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary directory beside ``path``; move it onto ``path`` only if the block succeeds.

    An existing ``path`` is replaced only after the new content is complete. Leftovers of killed writes
    to ``path`` are swept first (module docstring).
    """
    path = Path(path)
    _make_parent(path)
    old = path.with_name(f".{path.name}.old")
    sweep_leftovers(path.parent, path.name, ".partial")
    try:
        recover_old(path, old)
        tmp = Path(tempfile.mkdtemp(prefix=temp_prefix(path.name), suffix=".partial", dir=path.parent))
    except OSError as e:
        raise write_error(path, e) from None
    moved = False
    try:
        with live_temporary(tmp):
            yield tmp
        os.chmod(tmp, _umask_mode(directory=True))
        if path.exists():
            shutil.rmtree(old, ignore_errors=True)
            os.replace(path, old)
            moved = True
            os.replace(tmp, path)
            moved = False
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(tmp, path)
    except BaseException as e:
        if moved and not path.exists():
            os.replace(old, path)  # interrupted between the renames: the previous version stays
        shutil.rmtree(tmp, ignore_errors=True)
        if _is_write_error(e):
            raise write_error(path, e) from None
        raise


def save_figure(fig, path: str | os.PathLike, dpi: float | None = None) -> Path:
    """Write a matplotlib figure atomically (format from the suffix of ``path``, else PNG); close it if pyplot
    made it (a bare ``matplotlib.figure.Figure`` has no pyplot manager and needs no closing)."""
    path = Path(path)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=dpi, format=path.suffix.lstrip(".").lower() or "png")
    if fig.canvas.manager is not None:
        import matplotlib.pyplot as plt

        plt.close(fig)
    return path
