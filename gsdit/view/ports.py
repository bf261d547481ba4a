"""Where the viewer listens: the first free port from the one asked for, on a host of this machine."""

from __future__ import annotations

import errno
import socket

from gsdit.errors import InputError

__all__ = ["PORT_TRIES", "LOCAL_HOSTS", "free_port"]

PORT_TRIES = 100
"""Ports tried from the one asked for (the first free one is taken)."""

LOCAL_HOSTS = ("127.0.0.1", "localhost", "::1")
"""Hosts only this machine reaches; any other ``--host`` exposes the page (a warning says so)."""

_TRY_NEXT = {errno.EADDRINUSE, errno.EACCES}


def free_port(host: str, port: int, tries: int = PORT_TRIES) -> int:
    """The first port from ``port`` that ``host`` can listen on; one-line errors for a bad host or none."""
    if isinstance(port, bool) or not isinstance(port, int) or not 0 <= port <= 65535:
        raise InputError(f"--port must be a number in 0..65535, got {port!r}")
    try:
        infos = socket.getaddrinfo(host, None, type=socket.SOCK_STREAM)
    except (socket.gaierror, UnicodeError) as e:
        raise InputError(f"--host {host}: not an address of this machine ({e})") from None
    family = infos[0][0]
    last: OSError | None = None
    for p in range(port, min(port + tries, 65536)) if port else [0]:
        with socket.socket(family, socket.SOCK_STREAM) as s:
            try:
                s.bind((host, p))
                s.listen(1)
                return int(s.getsockname()[1]) if p == 0 else p
            except OSError as e:
                last = e
                if e.errno not in _TRY_NEXT:  # in use / denied: try the next one
                    break
    why = last.strerror if last is not None and last.strerror else "in use"
    raise InputError(f"--host {host} --port {port}: cannot listen there ({why}); pass another --port")
