"""``gsdit view`` as a user runs it: a process that prints its URL, serves the page, and stops on SIGTERM;
a port in use is reported with the port taken instead."""

import os
import signal
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

from view.fixtures import free_local_port

ROOT = Path(__file__).resolve().parents[2]


def _start(*args):
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    code = "from gsdit.cli import main; main()"
    argv = [sys.executable, "-c", code, "view", *map(str, args)]
    return subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)


def _read_until(proc, prefix, timeout=90.0):
    lines, end = [], time.monotonic() + timeout
    while time.monotonic() < end:
        line = proc.stdout.readline()
        if not line:
            break
        lines.append(line)
        if line.startswith(prefix):
            return line, lines
    raise AssertionError(
        f"no line starting with {prefix!r}: {lines} {proc.stderr.read() if proc.poll() else ''}"
    )


def test_view_prints_its_url_and_serves_the_page(rendered):
    port = free_local_port()
    proc = _start(rendered, "--port", port)
    try:
        line, _ = _read_until(proc, "gsdit view: ")
        url = line.split()[2]
        assert url == f"http://127.0.0.1:{port}"
        with urllib.request.urlopen(url, timeout=10) as r:
            assert r.status == 200
    finally:
        proc.send_signal(signal.SIGTERM)
        proc.wait(timeout=30)


def test_view_says_which_port_it_took(rendered):
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen(1)
        port = busy.getsockname()[1]
        proc = _start(rendered, "--port", port)
        try:
            line, lines = _read_until(proc, "gsdit view: ")
            taken = int(line.split()[2].rsplit(":", 1)[1])
            assert taken != port
            assert any(f"port {port} is in use: serving on {taken}" in x for x in lines)
        finally:
            proc.send_signal(signal.SIGTERM)
            proc.wait(timeout=30)
