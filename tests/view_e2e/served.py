"""A rendered synthetic clip and ``gsdit view`` in a subprocess on 127.0.0.1: shared by the browser test and
the page benchmark (benchmarks/view_page.py)."""

import os
import queue
import re
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
from browser import wait_http

from gsdit.cli import main
from gsdit.io.video import write_video
from gsdit.synth import make_scene, render_scene

REPO = Path(__file__).resolve().parents[2]
T, H, W = 9, 96, 128
CAMERA = "arcball-left-30"


def render_clip(d, num_frames=T, height=H, width=W):
    """OUT = d/out: a synthetic clip (9 frames 96x128 by default) through ``gsdit render -t arcball:left``."""
    d = Path(d)
    r = render_scene(make_scene(seed=4, num_frames=num_frames, height=height, width=width))
    write_video(d / "clip.mp4", r.rgb, fps=8, crf=12)
    np.save(d / "depth.npy", r.depth)
    out = d / "out"
    argv = ["render", d / "clip.mp4", "--depth", d / "depth.npy", "--out", out, "-t", "arcball:left"]
    try:
        main([str(a) for a in argv])
    except SystemExit as e:
        assert not e.code, f"gsdit render failed ({e.code})"
    assert (out / CAMERA / "guidance.mp4").is_file()
    return out


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Server:
    """``gsdit view OUT --port P`` in a subprocess; ``url`` is the address it prints."""

    def __init__(self, out, port, *extra):
        code = "import sys; from gsdit.cli import main; main(sys.argv[1:])"
        env = dict(os.environ, PYTHONPATH=str(REPO), PYTHONUNBUFFERED="1")
        self.proc = subprocess.Popen(
            [sys.executable, "-c", code, "view", str(out), "--port", str(port), *extra],
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            env=env,
        )
        self.lines: queue.Queue = queue.Queue()
        self.log: list[str] = []
        threading.Thread(target=self._read, daemon=True).start()
        self.url = self._wait_url(port)

    def _read(self):
        for line in self.proc.stdout:
            self.lines.put(line)
        self.lines.put(None)

    def _wait_url(self, port, timeout=60.0):
        t0 = time.monotonic()
        while time.monotonic() - t0 < timeout:
            try:
                line = self.lines.get(timeout=0.5)
            except queue.Empty:
                continue
            if line is None:
                break
            self.log.append(line)
            m = re.search(r"http://127\.0\.0\.1:(\d+)", line)
            if m:
                url = f"http://127.0.0.1:{m.group(1)}/"
                wait_http(url, timeout=max(1.0, timeout - (time.monotonic() - t0)))
                return url
        self.stop()
        raise RuntimeError("gsdit view printed no URL:\n" + "".join(self.log))

    def stop(self):
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(timeout=10)
