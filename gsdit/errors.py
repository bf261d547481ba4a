"""The one exception type for bad user input.

Library code raises :class:`InputError` (a ``ValueError``) with a one-line message that names the bad
argument, file or value. The CLI turns it into ``error: <message>`` on stderr and exit code 2.
"""

__all__ = ["InputError", "MethodUnavailable"]


class InputError(ValueError):
    """Bad user input: a missing or unreadable file, a wrong shape, a non-finite value."""


class MethodUnavailable(InputError, NotImplementedError):
    """A known method that cannot run here (e.g. a tracker without trained weights)."""
