"""Headless Chromium for the viewer's browser test and its page benchmark.

Chromium and chromedriver come from Debian's packages (``make browser`` or ``.ci/run`` installs them);
Selenium drives them. ``find_browser`` returns the two executables, or None with the reason they cannot be
used, so the test skips instead of failing on a machine without them. WebGL runs on SwiftShader (software
GL through ANGLE), as there is no GPU."""

import shutil
import subprocess
import time
from pathlib import Path

# Software WebGL: ANGLE on SwiftShader; --enable-unsafe-swiftshader is needed since Chromium 137, which no
# longer falls back to SwiftShader for WebGL by itself.
FLAGS = (
    "--headless=new",
    "--use-gl=angle",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
    "--ignore-gpu-blocklist",
    "--no-sandbox",  # the CI container runs as root, where Chromium's sandbox cannot start
    "--disable-dev-shm-usage",
    "--no-first-run",
    "--disable-extensions",
)


def _version(exe):
    out = subprocess.run([exe, "--version"], capture_output=True, text=True, timeout=30).stdout
    words = [w for w in out.split() if w[:1].isdigit() and "." in w]
    return words[0] if words else ""


def find_browser():
    """(chromium, chromedriver) paths, or (None, reason)."""
    try:
        import selenium  # noqa: F401
    except ImportError:
        return None, "selenium is not installed (pip install -e '.[dev]')"
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    driver = shutil.which("chromedriver")
    if not chromium or not driver:
        return None, "chromium/chromedriver not installed (as root: make browser)"
    vc, vd = _version(chromium), _version(driver)
    if vc.split(".")[0] != vd.split(".")[0]:
        return None, f"chromium {vc} and chromedriver {vd} differ (as root: make browser)"
    return (chromium, driver), ""


def start_browser(width=1400, height=900):
    """A headless Chromium driven by Selenium (the caller quits it)."""
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    found, reason = find_browser()
    if found is None:
        raise RuntimeError(reason)
    chromium, driver = found
    opts = webdriver.ChromeOptions()
    opts.binary_location = chromium
    for f in FLAGS:
        opts.add_argument(f)
    opts.add_argument(f"--window-size={width},{height}")
    # The driver path is given, so Selenium Manager (which would download one) never runs.
    browser = webdriver.Chrome(service=Service(executable_path=driver), options=opts)
    browser.set_page_load_timeout(60)
    browser.set_script_timeout(60)
    return browser


def webgl_renderer(browser):
    """The WebGL renderer string of the page's GL (None when WebGL is unavailable)."""
    return browser.execute_script(
        "const g = document.createElement('canvas').getContext('webgl2')"
        " || document.createElement('canvas').getContext('webgl');"
        "if (!g) return null;"
        "const d = g.getExtension('WEBGL_debug_renderer_info');"
        "return d ? g.getParameter(d.UNMASKED_RENDERER_WEBGL) : g.getParameter(g.RENDERER);"
    )


def wait_http(url, timeout=60.0):
    """Wait until ``url`` answers (bounded)."""
    import urllib.request

    t0 = time.monotonic()
    while True:
        try:
            with urllib.request.urlopen(url, timeout=5):
                return
        except OSError:
            if time.monotonic() - t0 > timeout:
                raise TimeoutError(f"{url} did not answer in {timeout:.0f} s") from None
            time.sleep(0.2)


def screenshot(browser, path):
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    browser.save_screenshot(str(path))
    return Path(path)
