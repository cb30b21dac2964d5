"""The built docs as a reader sees them: the index page and a guide rendered by headless
Chromium, served from 127.0.0.1.

A check page on the same server loads the page in a frame and writes what the browser
made of it (title, navigation links, every image's natural size) into its own DOM,
which Chromium's --dump-dom prints; a screenshot of each page is written to
docs/_build/screenshots/ (path printed). Without Chromium the test is skipped with
that reason, and .ci/run says so in one line.
"""

from __future__ import annotations

import functools
import html
import json
import re
import shutil
import struct
import subprocess
import tempfile
import threading
from http.server import SimpleHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path

import pytest

from docs_build import DOCS

BROWSERS = ("chromium", "chromium-browser", "google-chrome")
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync"]
WINDOW = (1280, 1400)
SCREENSHOTS = DOCS / "_build" / "screenshots"
CHECK = "/__woven_check__.html"
CHECK_PAGE = """<!doctype html><html><head><title>check</title></head><body>
<pre id="result">pending</pre><iframe id="page" width="%d" height="%d"></iframe>
<script>
var frame = document.getElementById('page');
frame.addEventListener('load', function () {
  var d = frame.contentDocument;
  var images = Array.prototype.map.call(d.images, function (i) {
    return {src: i.getAttribute('src'), complete: i.complete, width: i.naturalWidth,
            height: i.naturalHeight}; });
  var nav = Array.prototype.map.call(d.querySelectorAll('div.sphinxsidebar a.reference'),
    function (a) { return a.textContent.trim(); });
  document.getElementById('result').textContent =
    'RESULT' + JSON.stringify({title: d.title, nav: nav, images: images}) + 'END';
});
frame.src = %s;
</script></body></html>"""
GUIDES = ["A first sweep", "Scene files and presets", "Domains and the smallest exact model",
          "Weaves", "Sensitivities", "Fitting to measurements", "Studies", "Reading the results"]


def find_browser() -> str | None:
    return next((p for p in map(shutil.which, BROWSERS) if p), None)


class _Handler(SimpleHTTPRequestHandler):
    def do_GET(self):  # noqa: N802 - the http.server name
        if self.path.startswith(CHECK + "?page="):
            page = self.path.split("?page=", 1)[1]
            body = (CHECK_PAGE % (*WINDOW, json.dumps("/" + page))).encode()
            self.send_response(200)
            self.send_header("Content-Type", "text/html; charset=utf-8")
            self.send_header("Content-Length", str(len(body)))
            self.end_headers()
            self.wfile.write(body)
            return
        super().do_GET()

    def log_message(self, *args):
        pass


class _Served:
    """An http.server on 127.0.0.1 (a free port) serving ``folder`` and the check page."""

    def __init__(self, folder: Path):
        self.server = ThreadingHTTPServer(("127.0.0.1", 0),
                                          functools.partial(_Handler, directory=str(folder)))
        threading.Thread(target=self.server.serve_forever, daemon=True).start()
        self.url = f"http://127.0.0.1:{self.server.server_address[1]}"

    def close(self):
        self.server.shutdown()
        self.server.server_close()


@pytest.fixture(scope="module")
def site(built_docs):
    assert built_docs.returncode == 0, built_docs.log[-3000:]
    served = _Served(built_docs.out)
    yield served.url
    served.close()


def _browser() -> str:
    browser = find_browser()
    if browser is None:
        pytest.skip("no Chromium found (apt-get install chromium chromium-driver)")
    return browser


def _check(browser: str, url: str, page: str) -> dict:
    """What the browser made of ``page``: its title, navigation links and images."""
    proc = _chromium(browser, "--virtual-time-budget=15000",
                     f"--window-size={WINDOW[0]},{WINDOW[1]}", "--dump-dom",
                     f"{url}{CHECK}?page={page}")
    found = re.search(r"RESULT(.*?)END", proc.stdout, re.S)
    assert found, f"the check page did not report: {proc.stderr[-2000:]}"
    return json.loads(html.unescape(found.group(1)))


def _broken(images: list[dict]) -> list[dict]:
    return [i for i in images if not (i["complete"] and i["width"] > 0)]


def _chromium(browser: str, *args: str) -> subprocess.CompletedProcess:
    with tempfile.TemporaryDirectory(prefix="woven-chromium-") as profile:
        return subprocess.run([browser, *FLAGS, f"--user-data-dir={profile}", *args],
                              capture_output=True, text=True, timeout=120)


def _png_size(path: Path) -> tuple[int, int]:
    head = path.read_bytes()[:24]
    assert head[:8] == b"\x89PNG\r\n\x1a\n", path
    return struct.unpack(">II", head[16:24])


@pytest.mark.parametrize("page,title", [
    ("index.html", "woven_nlp"),
    ("guides/first-sweep.html", "A first sweep"),
])
def test_the_page_renders_with_its_title_navigation_and_images(site, page, title):
    browser = _browser()
    seen = _check(browser, site, page)
    assert seen["title"].startswith(title) and "woven_nlp documentation" in seen["title"]
    assert [g for g in GUIDES if g not in seen["nav"]] == [], seen["nav"]
    assert seen["images"], "the page shows its figure"
    assert _broken(seen["images"]) == []

    SCREENSHOTS.mkdir(parents=True, exist_ok=True)
    shot = SCREENSHOTS / (page.replace("/", "-").replace(".html", ".png"))
    shot.unlink(missing_ok=True)
    proc = _chromium(browser, f"--window-size={WINDOW[0]},{WINDOW[1]}", "--hide-scrollbars",
                     f"--screenshot={shot}", f"{site}/{page}")
    assert shot.is_file(), proc.stderr[-2000:]
    assert _png_size(shot) == WINDOW
    print(f"screenshot of {page}: {shot}")


def test_the_check_sees_a_broken_image_and_a_missing_navigation(tmp_path):
    """A page with one good and one missing image and no sidebar: the check must say so."""
    browser = _browser()
    shutil.copy(DOCS / "img" / "paper-fig5_2.png", tmp_path / "good.png")
    (tmp_path / "page.html").write_text(
        "<html><head><title>t</title></head><body><img src='good.png'>"
        "<img src='missing.png'></body></html>")
    served = _Served(tmp_path)
    try:
        seen = _check(browser, served.url, "page.html")
    finally:
        served.close()
    assert [i["src"] for i in _broken(seen["images"])] == ["missing.png"]
    assert seen["nav"] == [] and seen["title"] == "t"
