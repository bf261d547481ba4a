"""``gsdit view`` end to end in a real headless Chromium: the page loads the scene, two keyframes added and
saved through the GUI write a valid path, and "Look through" shows what ``gsdit render`` wrote for that
camera and frame (PSNR >= 40 dB against the decoded guidance video).

Chromium and chromedriver come from Debian (``make browser``; CI installs them); without them it skips.
Set GSDIT_VIEWER_SCREENSHOT=docs/img/viewer.png to refresh the README's screenshot."""

import io
import os
import time

import numpy as np
import page as P
from PIL import Image
from selenium.webdriver.common.action_chains import ActionChains
from selenium.webdriver.common.actions.wheel_input import ScrollOrigin
from selenium.webdriver.common.by import By
from served import CAMERA, T

from gsdit.camera import load_trajectory
from gsdit.io.video import read_video

LABELS = ["Time", "Play", "Camera", "Look through", "Add keyframe", "Save path", "Render path"]


def psnr(a, b):
    mse = np.mean((a.astype(np.float64) - b.astype(np.float64)) ** 2)
    return 10 * np.log10(255**2 / max(mse, 1e-12))


def _drag_view(browser, dx=60):
    """Orbit the viewer camera a little: a mouse drag on the 3D canvas."""
    canvas = max(browser.find_elements(By.TAG_NAME, "canvas"), key=lambda c: c.size["width"])
    ActionChains(browser).move_to_element(canvas).click_and_hold().move_by_offset(dx, 0).release().perform()


def _settled(browser, old_src, quiet=0.6):
    """The look-through src once it has changed from ``old_src`` and then stayed the same for ``quiet`` s."""
    src, _ = P.wait_new_image(browser, old_src)
    deadline = time.monotonic() + P.WAIT
    while time.monotonic() < deadline:
        time.sleep(quiet)
        now = P.image_src(browser)
        if now == src:
            return src
        src = now
    raise TimeoutError("the look-through image did not settle")


def _step_back(browser, wheel=14, dx=-80, dy=-40):
    """Dismiss viser's notices, then zoom the viewer camera out (mouse wheel) and orbit it a little."""
    for x in browser.find_elements(By.CSS_SELECTOR, ".mantine-Notification-closeButton"):
        x.click()
    canvas = max(browser.find_elements(By.TAG_NAME, "canvas"), key=lambda c: c.size["width"])
    origin = ScrollOrigin.from_element(canvas)
    for _ in range(wheel):
        ActionChains(browser).scroll_from_origin(origin, 0, 120).perform()
        time.sleep(0.05)
    ActionChains(browser).move_to_element(canvas).click_and_hold().move_by_offset(dx, dy).release().perform()
    time.sleep(1.5)


def _save_small(browser, path, limit=300_000):
    """The page as a palette PNG (under ``limit`` bytes for the repository)."""
    _step_back(browser)
    img = Image.open(io.BytesIO(browser.get_screenshot_as_png())).convert("RGB")
    img.quantize(colors=256, method=Image.Quantize.MEDIANCUT).save(path, optimize=True)
    assert os.path.getsize(path) <= limit, f"{path}: {os.path.getsize(path)} bytes"


def test_viewer_in_browser(browser, viewer, rendered, tmp_path):
    t_start = time.monotonic()
    browser.get(viewer.url)
    P.wait_for(browser, "the viser canvas and the GUI", lambda b: P.scene_ready(b, LABELS))
    P.wait_for(browser, "a look-through image", lambda b: P.image_src(b))
    time.sleep(1.0)  # let the point cloud and frustums arrive before the picture
    browser.save_screenshot(str(tmp_path / "viewer.png"))
    shot = tmp_path / "viewer.png"
    assert shot.stat().st_size > 10_000

    # Two keyframes through the GUI: at frame 0, then (camera moved) at the last frame; save as gsdit JSON.
    P.set_slider(browser, "Time", 0)
    P.click(browser, "Add keyframe")
    _drag_view(browser)
    P.set_slider(browser, "Time", T - 1)
    P.wait_for(browser, f"Time = {T - 1}", lambda b: P.value(b, "Time") == str(T - 1))
    P.click(browser, "Add keyframe")
    P.click(browser, "Save path")
    P.wait_for(browser, '"saved designed.trajectory.json"', lambda b: "saved" in P.status(b))
    assert "designed.trajectory.json" in P.status(browser)
    path = rendered / "designed.trajectory.json"
    traj = load_trajectory(path, num_frames=T)
    assert traj.c2w.shape == (T, 4, 4)
    assert np.isfinite(traj.c2w).all()

    # Look through the rendered camera at frame t: the frame `gsdit render` wrote, up to video coding.
    t = 4
    before = P.image_src(browser)
    P.choose(browser, "Camera", CAMERA)
    P.set_slider(browser, "Time", t)
    P.wait_for(browser, f"Time = {t}", lambda b: P.value(b, "Time") == str(t))
    src = _settled(browser, before)
    seen = P.read_image(browser, src)
    guidance, _ = read_video(rendered / CAMERA / "guidance.mp4")
    assert seen.shape == guidance[t].shape, (seen.shape, guidance[t].shape)
    p = psnr(seen, guidance[t])
    others = [psnr(seen, guidance[i]) for i in range(T) if i != t]
    print(f"look-through PSNR {p:.1f} dB at frame {t}; other frames <= {max(others):.1f} dB")
    assert p >= 40.0, f"look-through vs guidance frame {t}: {p:.1f} dB"
    assert p > max(others), "the look-through image is not frame t"
    if os.environ.get("GSDIT_VIEWER_SCREENSHOT"):  # the README's picture: the path designed, looking through
        _save_small(browser, os.environ["GSDIT_VIEWER_SCREENSHOT"])
    assert time.monotonic() - t_start < 90
