"""The browser fixture itself, on a trivial page served from 127.0.0.1: Chromium starts headless, loads the
page, has WebGL (software, SwiftShader) and takes a screenshot."""

import functools
import http.server
import threading

import page as P
from browser import webgl_renderer

PAGE = "<html><body><h1 id='x'>hello gsdit</h1><canvas></canvas></body></html>"


class Quiet(http.server.SimpleHTTPRequestHandler):
    def log_message(self, *args):
        pass


def test_browser_loads_a_page_with_webgl(browser, tmp_path):
    (tmp_path / "index.html").write_text(PAGE)
    handler = functools.partial(Quiet, directory=str(tmp_path))
    srv = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    threading.Thread(target=srv.serve_forever, daemon=True).start()
    try:
        browser.get(f"http://127.0.0.1:{srv.server_port}/index.html")
        P.wait_for(browser, "the heading", lambda b: "hello gsdit" in b.find_element("id", "x").text, 10)
        assert webgl_renderer(browser), "no WebGL in headless Chromium"
        browser.save_screenshot(str(tmp_path / "shot.png"))
        assert (tmp_path / "shot.png").stat().st_size > 1000
    finally:
        srv.shutdown()
        srv.server_close()
