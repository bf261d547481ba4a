"""A rendered synthetic clip and ``gsdit view`` in a subprocess on 127.0.0.1: shared by the browser test and
the page benchmark (benchmarks/view_page.py)."""

import os
import queue
import re
import signal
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

REPO = Path(__file__).resolve().parents[2]
T, H, W = 9, 96, 128
CAMERA = "arcball-left-30"


def smooth_clip(num_frames=T, height=H, width=W):
    """A clip x264 codes almost losslessly: a smooth, nearly grey texture (weak colour, little chroma for
    yuv420 to lose) drifting sideways over a tilted surface with a bump (parallax and holes for the arcball).
    ``gsdit render`` at crf 18 keeps >= 42 dB of its rendered frames, so the browser test's 40 dB compares
    the viewer with the render, not the codec with itself (synth's textured scenes code to ~35 dB).
    Returns (rgb uint8 [T, H, W, 3], depth float32 [T, H, W] in metres)."""
    y, x = np.mgrid[0:height, 0:width] / np.array([height, width], dtype=np.float64)[:, None, None]
    frames = []
    for t in range(num_frames):
        v = 0.5 + 0.25 * np.sin(2 * np.pi * (x + 0.05 * t)) + 0.15 * np.cos(2 * np.pi * y)
        v = v + 0.1 * np.sin(12 * np.pi * x) * np.sin(8 * np.pi * y)
        rgb = np.stack([v + 0.06 * np.cos(np.pi * x), v, v + 0.06 * np.sin(np.pi * y)], -1)
        frames.append((rgb * 255).clip(0, 255).astype(np.uint8))
    bump = 0.5 * np.exp(-((x - 0.5) ** 2 + (y - 0.55) ** 2) / 0.02)
    depth = (2.0 + 0.3 * np.sin(np.pi * x) - bump).astype(np.float32)
    return np.stack(frames), np.repeat(depth[None], num_frames, 0)


def render_clip(d, num_frames=T, height=H, width=W):
    """OUT = d/out: :func:`smooth_clip` through ``gsdit render -t arcball:left --save-field`` (the viewer
    loads the very field the render used)."""
    d = Path(d)
    rgb, depth = smooth_clip(num_frames, height, width)
    write_video(d / "clip.mp4", rgb, fps=8, crf=12)
    np.save(d / "depth.npy", depth)
    out = d / "out"
    argv = ["render", d / "clip.mp4", "--depth", d / "depth.npy", "--out", out, "-t", "arcball:left"]
    argv.append("--save-field")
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

    CODE = "import sys; from gsdit.cli import main; main(sys.argv[1:])"  # `gsdit`, from this checkout

    def __init__(self, out, port, *extra):
        code = self.CODE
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
        """Ctrl-C (the viewer stops its threads and server), then a kill if it is still there after 10 s."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(timeout=10)
