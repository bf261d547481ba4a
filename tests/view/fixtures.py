"""Sizes of the viewer tests' clip and a free local port (imported as ``view.fixtures``)."""

import socket

T, H, W = 6, 40, 56


def free_local_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]
