"""Building the documentation in a test, and reading the built pages back.

The build is the documented command, ``python -m sphinx -W --keep-going -b html docs
OUT``: warnings are errors, and docs/_ext/woven_docs.py runs every code block of
the guides and the gallery's scripts while it builds.
"""

from __future__ import annotations

import os
import subprocess
import sys
from dataclasses import dataclass
from html.parser import HTMLParser
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"
BUILD_TIMEOUT_S = 600


@dataclass
class Build:
    out: Path
    returncode: int
    log: str

    @property
    def warnings(self) -> list[str]:
        return [line for line in self.log.splitlines() if "WARNING:" in line or "ERROR:" in line]


def build_docs(src: Path, out: Path, *overrides: str) -> Build:
    """Build the HTML pages of ``src`` into ``out``; ``overrides`` are ``-D name=value``."""
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [str(ROOT), *filter(None, [os.environ.get("PYTHONPATH")])]),
        OPENBLAS_NUM_THREADS="1", MPLBACKEND="Agg")
    cmd = [sys.executable, "-m", "sphinx", "-W", "--keep-going", "-E", "-j", "2", "-q",
           "-b", "html", "-d", str(out / ".doctrees")]
    for item in overrides:
        cmd += ["-D", item]
    proc = subprocess.run([*cmd, str(src), str(out)], cwd=ROOT, env=env, capture_output=True,
                          text=True, timeout=BUILD_TIMEOUT_S)
    return Build(out, proc.returncode, proc.stdout + proc.stderr)


class PageParser(HTMLParser):
    """Links, images, element ids and cross-references outside a link, of one page."""

    def __init__(self):
        super().__init__(convert_charrefs=True)
        self.links: list[str] = []
        self.images: list[str] = []
        self.ids: set[str] = set()
        self.unlinked_xrefs: list[str] = []
        self.title = ""
        self._in_title = False
        self._open_links = 0
        self._xref_text: list[str] | None = None

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if "id" in a:
            self.ids.add(a["id"])
        if tag == "a":
            self._open_links += 1
            if a.get("href"):
                self.links.append(a["href"])
            if a.get("name"):
                self.ids.add(a["name"])
        elif tag == "img":
            self.images.append(a.get("src", ""))
        elif tag == "title":
            self._in_title = True
        elif tag == "code" and "xref" in (a.get("class") or "").split() and not self._open_links:
            self._xref_text = []

    def handle_endtag(self, tag):
        if tag == "a":
            self._open_links = max(0, self._open_links - 1)
        elif tag == "title":
            self._in_title = False
        elif tag == "code" and self._xref_text is not None:
            self.unlinked_xrefs.append("".join(self._xref_text))
            self._xref_text = None

    def handle_data(self, data):
        if self._in_title:
            self.title += data
        if self._xref_text is not None:
            self._xref_text.append(data)


def parse_page(path: Path) -> PageParser:
    parser = PageParser()
    parser.feed(path.read_text(encoding="utf-8"))
    return parser


def pages(out: Path) -> list[Path]:
    """The built pages, without Sphinx's copies of the sources and its static files."""
    return sorted(p for p in out.rglob("*.html")
                  if not {"_sources", "_static", "_modules"} & set(p.relative_to(out).parts))
