"""The documentation builds with warnings as errors, every link and image of it resolves,
every code block of the guides is run or marked as output, and the API reference
holds every public name. A copy with a broken link, a missing image and a failing
example must fail to build, naming each.
"""

from __future__ import annotations

import importlib
import importlib.util
import re
import shutil
from pathlib import Path
from urllib.parse import unquote, urlsplit

import woven_nlp
from docs_build import DOCS, ROOT, build_docs, pages, parse_page

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def _extension():
    spec = importlib.util.spec_from_file_location("woven_docs", DOCS / "_ext" / "woven_docs.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _sources() -> list[Path]:
    return sorted(p for p in DOCS.rglob("*.md")
                  if not {"_build", "_generated"} & set(p.relative_to(DOCS).parts))


def test_docs_build_without_a_warning(built_docs):
    assert built_docs.returncode == 0, built_docs.log[-3000:]
    assert built_docs.warnings == []
    assert (built_docs.out / "index.html").is_file()


def test_every_internal_link_and_image_of_the_built_pages_resolves(built_docs):
    assert built_docs.returncode == 0, built_docs.log[-3000:]
    parsed = {p: parse_page(p) for p in pages(built_docs.out)}
    ids = {p.resolve(): page.ids for p, page in parsed.items()}
    broken, checked_images = [], 0
    for path, page in parsed.items():
        where = path.relative_to(built_docs.out)
        for href in page.links:
            url = urlsplit(href)
            if url.scheme or href.startswith("//"):
                continue  # external (the theme's own links); nothing is loaded from them
            target = (path.parent / unquote(url.path)).resolve() if url.path else path.resolve()
            if not target.is_file():
                broken.append(f"{where}: link {href}")
            elif url.fragment and target.suffix == ".html" and target in ids \
                    and url.fragment not in ids[target]:
                broken.append(f"{where}: anchor {href}")
        for src in page.images:
            url = urlsplit(src)
            assert not url.scheme, f"{where}: image from the network {src}"
            target = (path.parent / unquote(url.path)).resolve()
            if not target.is_file() or (target.suffix == ".png"
                                        and target.read_bytes()[:8] != PNG_SIGNATURE):
                broken.append(f"{where}: image {src}")
            checked_images += 1
        if where.name != "api.html":  # docstrings may name internal modules, not documented
            broken += [f"{where}: unresolved cross-reference {x}" for x in page.unlinked_xrefs]
    assert broken == []
    # the index, the first sweep, the paper comparison and the gallery carry figures
    assert checked_images >= 15


def _code_blocks(text: str) -> list[str]:
    """The language of every fenced block of a Markdown page (directives as ``{name}``)."""
    langs, fence = [], None
    for line in text.splitlines():
        m = re.match(r"^(`{3,})(\S*)", line)
        if fence is None and m:
            fence = m.group(1)
            langs.append(m.group(2))
        elif fence is not None and line.strip() == fence:
            fence = None
    return langs


def test_every_code_block_of_the_pages_is_run_or_marked_as_output():
    ext = _extension()
    skip = {"verification", "benchmarks", "paper-results", "api"}
    seen = {"python": 0, "sh": 0, "toml": 0}
    for path in _sources():
        doc = path.relative_to(DOCS).with_suffix("").as_posix()
        for lang in _code_blocks(path.read_text()):
            if lang.startswith("{") or doc in skip:
                continue
            assert lang in ext.RUN | ext.OUTPUT, f"{doc}.md: code block {lang!r} is not run"
            seen[lang] = seen.get(lang, 0) + 1
    assert seen["python"] >= 10 and seen["sh"] >= 6 and seen["toml"] >= 1, seen


def _public_modules():
    """woven_nlp, and woven_nlp.study where this checkout has it."""
    yield woven_nlp
    if (Path(woven_nlp.__file__).parent / "study").is_dir():  # in this checkout
        yield importlib.import_module("woven_nlp.study")


def test_api_reference_documents_every_public_name(built_docs):
    assert built_docs.returncode == 0, built_docs.log[-3000:]
    ids = parse_page(built_docs.out / "api.html").ids
    for module in _public_modules():
        prefix = module.__name__
        missing = [name for name in module.__all__
                   if f"{prefix}.{name}" not in ids and f"module-{prefix}.{name}" not in ids]
        assert missing == [], prefix
    assert [name for name in woven_nlp.__all__ if not _own_docstring(name)] == []


def _own_docstring(name: str) -> str:
    """The docstring of a public name itself: not inherited, not a dataclass's signature."""
    obj = getattr(woven_nlp, name)
    doc = (obj.__dict__.get("__doc__") if isinstance(obj, type) else obj.__doc__) or ""
    return "" if doc.startswith(f"{name}(") else doc.strip()


def test_api_reference_carries_the_docstrings_formulas(built_docs):
    """The Kawabata law of kawabata.py's docstring and the sweep's docstring are on the page."""
    html = (built_docs.out / "api.html").read_text()
    first_line = woven_nlp.sweep.__doc__.strip().splitlines()[0].strip()
    assert first_line.split()[0] in html
    assert "exp(" in html and "Eq. 19" in html


def _broken_copy(tmp: Path) -> Path:
    src = tmp / "docs"
    shutil.copytree(DOCS, src, ignore=shutil.ignore_patterns("_build", "_generated"))
    (src / "gallery.md").write_text("# Gallery\n\nNot run in this copy.\n")
    with open(src / "guides" / "results.md", "a") as fh:
        fh.write("\nSee [a page that is not there](no-such-page.md).\n")
    with open(src / "model.md", "a") as fh:
        fh.write("\n![a figure that is not there](img/no-such-figure.png)\n")
    with open(src / "guides" / "weaves.md", "a") as fh:
        fh.write("\n```python\nraise RuntimeError('this example fails')\n```\n")
    return src


def test_the_build_fails_on_a_broken_link_a_missing_image_and_a_failing_example(tmp_path):
    src = _broken_copy(tmp_path)
    build = build_docs(src, tmp_path / "html", f"woven_repo_root={ROOT}",
                       "woven_examples_only=guides/weaves")
    assert build.returncode != 0
    warnings = build.warnings
    assert len(warnings) == 3, warnings
    assert any("results.md" in w and "no-such-page" in w for w in warnings), warnings
    assert any("model.md" in w and "no-such-figure.png" in w for w in warnings), warnings
    assert any("weaves.md" in w and "this example fails" in w for w in warnings), warnings


def test_a_failing_shell_block_a_bad_scene_and_an_unmarked_block_are_warnings(tmp_path):
    src = tmp_path / "docs"
    src.mkdir()
    shutil.copy(DOCS / "conf.py", src / "conf.py")
    shutil.copytree(DOCS / "_ext", src / "_ext")
    (src / "index.md").write_text(
        "# Index\n\n```sh\nwoven-nlp sweep --preset no-such-preset\n```\n\n"
        "```toml\nname = 'x'\n[warp]\ndiameter_m = 1.0\n```\n\n```ini\n[x]\n```\n")
    build = build_docs(src, tmp_path / "html", f"woven_repo_root={ROOT}")
    assert build.returncode != 0
    warnings = build.warnings
    assert len(warnings) == 3, warnings
    assert "index.md:3" in warnings[0] and "exit status 2" in warnings[0], warnings
    assert "index.md:7" in warnings[1] and "SceneError" in warnings[1], warnings
    assert "index.md:13" in warnings[2] and "neither run nor marked" in warnings[2], warnings


def test_the_readme_example_runs_and_its_links_resolve(tmp_path, monkeypatch):
    text = (ROOT / "README.md").read_text()
    blocks = re.findall(r"^```python\n(.*?)^```", text, re.M | re.S)
    assert len(blocks) == 1 and len(blocks[0].strip().splitlines()) <= 10
    monkeypatch.chdir(tmp_path)
    exec(compile(blocks[0], "README.md", "exec"), {"__name__": "readme"})  # noqa: S102
    assert (tmp_path / "sweep.csv").is_file()
    for target in re.findall(r"\]\(([^)#]+)", text):
        assert (ROOT / target).is_file(), target
    assert "pip install -e . && woven-nlp sweep --preset glass-case1" in text
    assert 'pip install -e ".[test]" && python -m pytest -q' in text
