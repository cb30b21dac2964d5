"""Executed documentation: the code blocks of every page run when the docs are built,
and the gallery's scripts run with their figures embedded.

* ```` ```python ```` blocks of a page run in order in one namespace (as in a
  notebook), in a fresh temporary folder holding links to the repository's
  ``examples/`` and ``scripts/``;
* ```` ```sh ```` blocks run in ``bash -e`` in the same folder, ``woven-nlp``
  being this checkout's ``python -m woven_nlp``;
* ```` ```toml ```` blocks are read by tomllib, and those with a ``[warp]`` table
  as scenes (:func:`woven_nlp.loads_scene`); a block captioned with a file name
  (``:caption: study.toml``) is written to that file for the blocks after it;
* ```` ```text ```` blocks are output (or a formula) and are not run; a block of any other
  language is an error, so nothing is left unchecked by accident.

A page listed in the ``woven_examples_require`` setting ({page: module}) runs its
blocks only where that module can be imported.

A failing block, a failing gallery script or a figure it did not write is a
warning at its line; the docs are built with ``-W``, so each fails the build.

The gallery directive::

    ```{gallery-script} scripts/reproduce_paper.py
    :args: --quick --out {out}
    :figures: fig5_2.png fig5_6.png

    Caption (Markdown).
    ```

runs the script (or, for ``woven-nlp``, the command line) from the
repository root with ``{out}`` a folder under ``_generated/`` of the source
folder, embeds the listed figures and shows what
the script printed.
"""

from __future__ import annotations

import contextlib
import importlib
import importlib.util
import inspect
import io
import os
import shlex
import subprocess
import sys
import tempfile
import tomllib
import traceback
from pathlib import Path

from docutils import nodes
from docutils.parsers.rst import directives
from docutils.statemachine import StringList
from sphinx.util import logging
from sphinx.util.docutils import SphinxDirective

log = logging.getLogger(__name__)

RUN = {"python", "sh", "bash", "toml"}
OUTPUT = {"text"}
TIMEOUT_S = 300


def repo_root(app) -> Path:
    return Path(app.config.woven_repo_root or Path(app.srcdir).parent).resolve()


def child_env(root: Path) -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(root), *filter(None, [env.get("PYTHONPATH")])])
    env.setdefault("OPENBLAS_NUM_THREADS", "1")
    env["MPLBACKEND"] = "Agg"
    return env


def _workdir(root: Path) -> tempfile.TemporaryDirectory:
    tmp = tempfile.TemporaryDirectory(prefix="woven-docs-")
    for name in ("examples", "scripts"):
        if (root / name).is_dir():
            os.symlink(root / name, Path(tmp.name) / name)
    return tmp


def _run_python(code: str, namespace: dict, where: str) -> str | None:
    out = io.StringIO()
    try:
        with contextlib.redirect_stdout(out):
            exec(compile(code, where, "exec"), namespace)  # noqa: S102 - the docs' own examples
    except Exception:  # noqa: BLE001 - any failure of an example is reported
        return traceback.format_exc(limit=-3).strip().splitlines()[-1]
    return None


def _run_sh(code: str, cwd: str, root: Path) -> str | None:
    prelude = f'woven-nlp() {{ "{sys.executable}" -m woven_nlp "$@"; }}\n' \
              f'python() {{ "{sys.executable}" "$@"; }}\n'
    proc = subprocess.run(["bash", "-e", "-c", prelude + code], cwd=cwd, env=child_env(root),
                          capture_output=True, text=True, timeout=TIMEOUT_S)
    if proc.returncode != 0:
        tail = (proc.stderr.strip() or proc.stdout.strip()).splitlines()[-1:] or [""]
        return f"exit status {proc.returncode}: {tail[0]}"
    return None


def _check_toml(code: str) -> str | None:
    import woven_nlp

    try:
        data = tomllib.loads(code)
        if "warp" in data:
            woven_nlp.loads_scene(code)
    except Exception as exc:  # noqa: BLE001
        return f"{type(exc).__name__}: {exc}"
    return None


def available(module_name: str, root: Path) -> bool:
    """Whether ``module_name`` can be imported (``root``, the checkout being built, is
    kept for the callers' sake: the docs are built against the installed package)."""
    try:
        return importlib.util.find_spec(module_name) is not None
    except ModuleNotFoundError:
        return False


def _caption(block) -> str | None:
    """The caption of a captioned code block (``:caption: study.toml``), else None."""
    parent = block.parent
    if isinstance(parent, nodes.container) and "literal-block-wrapper" in parent["classes"]:
        return parent[0].astext().strip() or None
    return None


def run_examples(app, doctree) -> None:
    """Run every code block of the page just read (see the module docstring)."""
    docname = app.env.docname
    only = app.config.woven_examples_only
    only = only.split(",") if isinstance(only, str) else list(only)
    if docname in app.config.woven_examples_skip or docname.startswith("_generated") or (
            any(only) and docname not in only):
        return
    needed = app.config.woven_examples_require.get(docname)
    if needed and not available(needed, repo_root(app)):
        log.info(f"{docname}: {needed} is not installed, its examples are not run")
        return
    blocks = [n for n in doctree.findall(nodes.literal_block)
              if not n.get("woven_output")]
    if not blocks:
        return
    root = repo_root(app)
    namespace = {"__name__": f"docs.{docname}"}
    here = os.getcwd()
    with _workdir(root) as cwd:
        os.chdir(cwd)
        try:
            for block in blocks:
                lang = (block.get("language") or "none").lower()
                where = f"{docname}.md:{block.line}"
                if lang in OUTPUT:
                    continue
                if lang not in RUN:
                    log.warning(f"code block in language {lang!r} is neither run nor marked "
                                f"as output (use ```text for output)", location=block)
                    continue
                code = block.astext()
                if lang == "python":
                    error = _run_python(code, namespace, where)
                elif lang == "toml":
                    error = _check_toml(code)
                    name = _caption(block)
                    if name and not error:
                        Path(cwd, name).write_text(code + "\n")
                else:
                    error = _run_sh(code, cwd, root)
                if error:
                    log.warning(f"example failed: {error}", location=block)
        finally:
            os.chdir(here)


class GalleryScript(SphinxDirective):
    """Run a script of the repository, embed the figures it wrote and what it printed."""

    required_arguments = 1
    has_content = True
    option_spec = {"args": directives.unchanged, "figures": directives.unchanged_required}

    def run(self):
        root = repo_root(self.env.app)
        if self.arguments[0] == "woven-nlp":
            script, command = root / "woven_nlp" / "cli.py", ["-m", "woven_nlp"]
            stem = "woven-nlp"
        else:
            script = root / self.arguments[0]
            command, stem = [str(script)], script.stem
        rel = Path("_generated") / stem
        out = Path(self.env.srcdir) / rel
        out.mkdir(parents=True, exist_ok=True)
        for old in out.iterdir():
            if old.is_file():
                old.unlink()
        args = shlex.split(self.options.get("args", "").replace("{out}", str(out)))
        self.env.note_dependency(str(script))
        try:
            proc = subprocess.run([sys.executable, *command, *args], cwd=root,
                                  env=child_env(root), capture_output=True, text=True,
                                  timeout=TIMEOUT_S)
        except (OSError, subprocess.TimeoutExpired) as exc:
            log.warning(f"gallery script {self.arguments[0]} failed: {exc}",
                        location=self.get_location())
            return []
        if proc.returncode != 0:
            tail = (proc.stderr.strip() or "no output").splitlines()[-1]
            log.warning(f"gallery script {self.arguments[0]} failed "
                        f"(exit {proc.returncode}): {tail}", location=self.get_location())
            return []
        section = nodes.container(classes=["woven-gallery"])
        caption = nodes.container()
        self.state.nested_parse(self.content, self.content_offset, caption)
        section += caption.children
        for name in self.options["figures"].split():
            if not (out / name).is_file():
                log.warning(f"gallery script {self.arguments[0]} did not write {name}",
                            location=self.get_location())
                continue
            section += nodes.image(uri=f"/{(rel / name).as_posix()}", alt=f"{stem}: {name}")
        printed = nodes.literal_block(proc.stdout, proc.stdout, language="text")
        printed["woven_output"] = True
        shown = self.arguments[0] if stem == "woven-nlp" else f"python {self.arguments[0]}"
        command = f"{shown} {self.options.get('args', '')}".replace("{out}", "OUT").strip()
        section += nodes.paragraph("", "", nodes.Text("What "),
                                   nodes.literal(command, command), nodes.Text(" printed:"))
        section += printed
        return [section]


class PublicApi(SphinxDirective):
    """The autodoc entries of the public names listed (one per line) that ``:module:``
    (default ``woven_nlp``) has: a function, a class, an exception or a module each by
    its own directive. A name the module does not have, or a module that is not
    there, is left out, so a page can list names that come with a module not every
    checkout has; the tests check that every name of each ``__all__`` is on the page."""

    has_content = True
    option_spec = {"module": directives.unchanged}

    def run(self):
        module_name = self.options.get("module", "woven_nlp")
        if not available(module_name, repo_root(self.env.app)):
            return []
        module = importlib.import_module(module_name)
        lines = []
        for name in (n.strip() for n in self.content if n.strip()):
            if not hasattr(module, name):
                continue
            obj = getattr(module, name)
            kind = ("automodule" if inspect.ismodule(obj) else
                    "autoexception" if isinstance(obj, type) and issubclass(obj, BaseException)
                    else "autoclass" if isinstance(obj, type) else "autofunction")
            lines.append(f".. {kind}:: {module_name}.{name}")
        # the page is MyST Markdown: the autodoc directives go in an eval-rst block
        lines = ["```{eval-rst}", *lines, "```"]
        container = nodes.container()
        self.state.nested_parse(StringList(lines, source=self.get_source_info()[0]),
                                self.content_offset, container)
        return container.children


def setup(app):
    app.add_config_value("woven_repo_root", "", "env")
    app.add_config_value("woven_examples_skip", [], "env")
    # Run the code blocks of these pages only (comma-separated; empty: every page).
    app.add_config_value("woven_examples_only", "", "env")
    # {page: module}: the page's blocks run only where the module can be imported.
    app.add_config_value("woven_examples_require", {}, "env")
    app.add_directive("public-api", PublicApi)
    app.add_directive("gallery-script", GalleryScript)
    app.connect("doctree-read", run_examples)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
