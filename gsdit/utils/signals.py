"""SIGTERM and SIGHUP end a run the way Ctrl-C does: as an exception, so that cleanup runs.

Python's default for SIGTERM/SIGHUP is to die on the spot, which leaves the temporary ``.partial`` entries
of :mod:`gsdit.io.atomic` behind. With :func:`terminate_gracefully` (or :func:`install`) those signals
raise :class:`Terminated`, a :class:`KeyboardInterrupt`, so every ``except BaseException`` / ``finally``
cleanup runs and code that already handles Ctrl-C handles these the same way. SIGKILL cannot be caught;
its leftovers are swept by the next write to the same target (:mod:`gsdit.io.atomic`).

Signal handlers can only be set in the main thread; elsewhere these functions do nothing.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator

__all__ = ["Terminated", "TERMINATING_SIGNALS", "install", "restore", "terminate_gracefully"]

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


def install() -> dict[int, object]:
    """Make SIGTERM and SIGHUP raise :class:`Terminated`; returns the previous handlers (for restore)."""
    if threading.current_thread() is not threading.main_thread():
        return {}
    previous = {}
    for sig in TERMINATING_SIGNALS:
        if signal.getsignal(sig) is signal.SIG_IGN:
            continue  # e.g. nohup: the user asked for the run to survive a hang-up
        previous[sig] = signal.signal(sig, _raise)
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
