"""SIGTERM and SIGHUP end a run the way Ctrl-C does: as an exception, so that cleanup runs.

Python's default for SIGTERM/SIGHUP is to die on the spot, which leaves the temporary ``.partial`` entries
of :mod:`gsdit.io.atomic` behind. With :func:`terminate_gracefully` (or :func:`install`) those signals
raise :class:`Terminated`, a :class:`KeyboardInterrupt`, so every ``except BaseException`` / ``finally``
cleanup runs and code that already handles Ctrl-C handles these the same way. SIGKILL cannot be caught;
its leftovers are swept by the next write to the same target (:mod:`gsdit.io.atomic`).

The command line uses the stricter :func:`exit_on_signal`: on SIGTERM or SIGHUP it removes every
temporary entry that is being written at that moment (each writer registers its entry with
:func:`live_temporary`) and exits at once with 128 + the signal's number. Raising from a signal handler can
be swallowed (in a finaliser or callback) or mangled (inside numba's dispatcher), so the run would go on or
fail with a traceback; removing the entries and exiting cannot.

Signal handlers can only be set in the main thread; elsewhere these functions do nothing.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import sys
import threading
from collections.abc import Iterator
from pathlib import Path

__all__ = [
    "Terminated",
    "TERMINATING_SIGNALS",
    "install",
    "restore",
    "terminate_gracefully",
    "exit_on_signal",
    "live_temporary",
    "remove_live_temporaries",
]

_LIVE: set[Path] = set()
"""Temporary entries being written right now (files or folders)."""

TERMINATING_SIGNALS = tuple(getattr(signal, n) for n in ("SIGTERM", "SIGHUP") if hasattr(signal, n))


class Terminated(KeyboardInterrupt):
    """Raised in the main thread when the process receives SIGTERM or SIGHUP."""

    def __init__(self, signum: int) -> None:
        self.signum = int(signum)
        super().__init__(f"terminated by {signal.Signals(self.signum).name}")

    @property
    def exit_code(self) -> int:
        """The shell's convention for a run ended by a signal: 128 + its number."""
        return 128 + self.signum


def _raise(signum, _frame) -> None:
    raise Terminated(signum)


@contextlib.contextmanager
def live_temporary(path: str | os.PathLike) -> Iterator[Path]:
    """Register ``path`` (a temporary file or folder being written) for the duration of the block."""
    path = Path(path)
    _LIVE.add(path)
    try:
        yield path
    finally:
        _LIVE.discard(path)


def remove_live_temporaries() -> int:
    """Remove every registered temporary entry; returns how many there were."""
    entries = list(_LIVE)
    for p in entries:
        if p.is_dir() and not p.is_symlink():
            shutil.rmtree(p, ignore_errors=True)
        else:
            with contextlib.suppress(OSError):
                p.unlink()
    return len(entries)


def _exit_now(signum, _frame) -> None:
    remove_live_temporaries()
    with contextlib.suppress(Exception):
        sys.stderr.write(f"\x1b[?25h\nterminated by {signal.Signals(signum).name}\n")  # cursor back on
        sys.stderr.flush()
    os._exit(128 + int(signum))


def install(hard: bool = False) -> dict[int, object]:
    """Make SIGTERM and SIGHUP raise :class:`Terminated` (``hard``: remove the live temporary entries and
    exit at once, see the module docstring); returns the previous handlers (for :func:`restore`)."""
    if threading.current_thread() is not threading.main_thread():
        return {}
    previous = {}
    for sig in TERMINATING_SIGNALS:
        if signal.getsignal(sig) is signal.SIG_IGN:
            continue  # e.g. nohup: the user asked for the run to survive a hang-up
        previous[sig] = signal.signal(sig, _exit_now if hard else _raise)
    return previous


def restore(previous: dict[int, object]) -> None:
    """Put back the handlers that :func:`install` returned."""
    if threading.current_thread() is not threading.main_thread():
        return
    for sig, handler in previous.items():
        signal.signal(sig, signal.SIG_DFL if handler is None else handler)


@contextlib.contextmanager
def terminate_gracefully() -> Iterator[None]:
    """Within the block SIGTERM and SIGHUP raise :class:`Terminated`; the old handlers come back after."""
    previous = install()
    try:
        yield
    finally:
        restore(previous)


@contextlib.contextmanager
def exit_on_signal() -> Iterator[None]:
    """Within the block SIGTERM and SIGHUP remove the live temporary entries and end the process with
    128 + the signal's number (the command line's policy); the old handlers come back after."""
    previous = install(hard=True)
    try:
        yield
    finally:
        restore(previous)
