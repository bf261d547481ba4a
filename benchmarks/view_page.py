"""Latency of ``gsdit view``'s look-through image in a real page, and the page's responsiveness while a
"Render path" job runs.

    .venv/bin/python benchmarks/view_page.py              # ~1-2 min on 2 cores
    .venv/bin/python benchmarks/view_page.py --n 40

A synthetic clip at 320x512 (48 frames) is rendered with ``gsdit render -t arcball:left``; ``gsdit view``
serves it on 127.0.0.1 and headless Chromium (Debian's package, software WebGL) opens the page. With the
camera "arcball-left-30" selected, the "Time" slider is changed through its number box N times; the
latency of one frame is measured inside the page: from the input event of the slider's box
(``performance.now()``) to the moment the "Look through" <img> gets a new src (a MutationObserver), i.e.
the round trip page -> server -> gsdit's rasterizer -> image coding -> page. Then two keyframes are added,
"Render path" is clicked, and while the Status says "rendering" the same time changes are repeated: the
page is responsive when they still update the image (count and median latency during the job).

The idle series runs twice in one run: with the viewer's default idle pre-rendering of the selected
camera's frames (``idle``: after the first second most changes are served from the frame cache) and with
``gsdit view --no-prefetch`` (``idle_no_prefetch``: every change waits for the rasterizer), so the cache's
share of the latency is visible.

Writes ``benchmarks/results/view_page.json`` (with the command). Wall-clock, noisy where other work shares
the cores.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests" / "view_e2e"))
sys.path.insert(0, str(REPO))

import page as P  # noqa: E402
from browser import find_browser, start_browser  # noqa: E402
from served import CAMERA, Server, free_port, render_clip  # noqa: E402

from gsdit.io.atomic import atomic_path  # noqa: E402

RESULTS = REPO / "benchmarks" / "results"
T, H, W = 48, 320, 512
WINDOW = (1400, 900)
TARGET_MS = 100  # the issue: a look-through frame at 320x512 reaches the page in <= 100 ms median

# Page-side clock: the last input event on a "Time" box, and every src the look-through <img> gets.
_INSTRUMENT = """
window.__gs = {input: [], img: []};
document.addEventListener('input', () => window.__gs.input.push(performance.now()), true);
const note = () => {
  const img = [...document.querySelectorAll('p')].find(p => p.textContent.trim() === 'Look through')
    ?.nextElementSibling?.querySelector('img');
  const src = img ? img.src : null;
  const l = window.__gs.img;
  if (src && (!l.length || l[l.length - 1][1] !== src)) l.push([performance.now(), src]);
};
new MutationObserver(note).observe(document.body, {subtree: true, childList: true, attributes: true,
  attributeFilter: ['src']});
note();
"""


# Resolves with the latency (ms) from the last input event after the first arguments[0] ones to the first
# look-through src after it, or null after arguments[1] ms: the wait runs inside the page, so no polling
# from here competes for the cores.
_AWAIT = """
const [n, ms, done] = arguments; const t0 = performance.now();
(function check() {
  const inp = window.__gs.input.slice(n);
  if (inp.length) {
    const last = inp[inp.length - 1];
    const img = window.__gs.img.find(e => e[0] > last);
    if (img) return done(img[0] - last);
  }
  if (performance.now() - t0 > ms) return done(null);
  setTimeout(check, 2);
})();
"""


def _one_change(browser, t, timeout=10.0):
    """Set "Time" to t; the page-side latency (ms) from the input event to a new look-through src."""
    n_in = browser.execute_script("return window.__gs.input.length")
    P.set_slider(browser, "Time", t)
    ms = browser.execute_async_script(_AWAIT, n_in, 1000 * timeout)
    if ms is None:
        raise TimeoutError(f"no look-through image for Time={t} in {timeout:.0f} s")
    return ms


def _series(browser, n, times, until=None):
    out = []
    for i in range(n):
        if until is not None and not until():
            break
        try:
            out.append(_one_change(browser, times[i % len(times)]))
        except TimeoutError:
            out.append(None)
    return out


def _summary(ms):
    ok = [m for m in ms if m is not None]
    return {
        "n": len(ms),
        "updated": len(ok),
        "median_ms": statistics.median(ok) if ok else None,
        "p90_ms": sorted(ok)[int(0.9 * (len(ok) - 1))] if ok else None,
        "max_ms": max(ok) if ok else None,
        "times_ms": [None if m is None else round(m, 1) for m in ms],
    }


# distinct frames, one key each, alternating so every change needs a new image
TIMES = [1, 7, 3, 9, 5, 0, 8, 2, 6, 4]


def _open_page(browser, server):
    """Open the page, wait for the GUI and an image, instrument it and select CAMERA."""
    browser.get(server.url)
    P.wait_for(browser, "the GUI", lambda b: P.scene_ready(b, ["Time", "Camera", "Look through"]))
    P.wait_for(browser, "a look-through image", lambda b: P.image_src(b))
    browser.execute_script(_INSTRUMENT)
    P.choose(browser, "Camera", CAMERA)
    time.sleep(1.0)


def _idle_only(out, n, times, *extra):
    server = Server(out, free_port(), *extra)
    browser = start_browser(*WINDOW)
    try:
        _open_page(browser, server)
        _series(browser, 3, times)  # warm-up
        return _summary(_series(browser, n, times))
    finally:
        browser.quit()
        server.stop()


def run(n):
    found, reason = find_browser()
    if found is None:
        raise SystemExit(f"view_page: {reason}")
    res = {}
    with tempfile.TemporaryDirectory() as d:
        t0 = time.perf_counter()
        out = render_clip(d, num_frames=T, height=H, width=W)
        res["render_s"] = time.perf_counter() - t0
        res["idle_no_prefetch"] = _idle_only(out, n, TIMES, "--no-prefetch")
        server = Server(out, free_port())
        browser = start_browser(*WINDOW)
        try:
            _open_page(browser, server)
            img = P.read_image(browser, P.image_src(browser))
            res["image_shape"] = list(img.shape)
            times = TIMES
            _series(browser, 3, times)  # warm-up
            res["idle"] = _summary(_series(browser, n, times))

            # responsiveness during a render job of the designed path
            P.set_slider(browser, "Time", 0)
            P.click(browser, "Add keyframe")
            P.set_slider(browser, "Time", T - 1)
            P.click(browser, "Add keyframe")
            P.choose(browser, "Camera", CAMERA)
            P.click(browser, "Render path")
            t_job = time.perf_counter()
            during, log = [], []
            for i in range(4 * n):  # time changes until the job is done; those while it runs count
                st = P.status(browser).strip()
                if "rendered" in st or "error" in st:
                    break
                try:
                    ms = _one_change(browser, times[i % len(times)])
                except TimeoutError:
                    ms = None
                at = round(time.perf_counter() - t_job, 2)
                log.append([at, None if ms is None else round(ms, 1), st[:40]])
                if "rendering" in st:
                    during.append(ms)
            P.wait_for(browser, '"rendered" in Status', lambda b: "rendered" in P.status(b), 300)
            res["job"] = {
                **_summary(during),
                "job_s": time.perf_counter() - t_job,
                "status_after": P.status(browser).strip()[:80],
                "changes": log,  # [seconds since the click, latency ms, Status before the change]
            }
        finally:
            browser.quit()
            server.stop()
    return res


def _browser_version():
    import subprocess

    found, _ = find_browser()
    return subprocess.run([found[0], "--version"], capture_output=True, text=True).stdout.strip()


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--n", type=int, default=30, help="time changes per series (>= 20)")
    ap.add_argument("--out", type=Path, default=RESULTS)
    args = ap.parse_args(argv)
    res = {
        "command": " ".join([".venv/bin/python", "benchmarks/view_page.py", *(argv or sys.argv[1:])]),
        "clip": {"frames": T, "height": H, "width": W, "camera": CAMERA},
        "machine": {"cpu": platform.processor() or platform.machine(), "python": platform.python_version()},
        "browser": _browser_version(),
        "window": list(WINDOW),
        "load_avg_before": os.getloadavg(),
    }
    res.update(run(max(args.n, 20)))
    res["target_ms"] = TARGET_MS
    res["meets_target"] = res["idle"]["median_ms"] is not None and res["idle"]["median_ms"] <= TARGET_MS
    # responsive: changes made while the job runs update the image (at least 3, each within 1 s)
    job = res["job"]
    res["responsive_during_job"] = job["updated"] >= 3 and (job["max_ms"] or 1e9) <= 1000
    res["load_avg_after"] = os.getloadavg()
    args.out.mkdir(parents=True, exist_ok=True)
    with atomic_path(args.out / "view_page.json") as tmp:
        tmp.write_text(json.dumps(res, indent=2) + "\n")
    series = ("idle", "idle_no_prefetch", "job")
    print(json.dumps({k: v for k, v in res.items() if k not in series}, indent=1))
    print("meets_target", res["meets_target"], "responsive_during_job", res["responsive_during_job"])
    for k in series:
        print(k, {a: b for a, b in res[k].items() if a != "times_ms"})
    print(f"wrote {args.out / 'view_page.json'}")


if __name__ == "__main__":
    main()
