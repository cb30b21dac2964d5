"""Sphinx configuration of the woven_nlp documentation.

Build: ``python -m sphinx -W -b html docs docs/_build/html`` (after
``pip install -e ".[docs]"``). The guides are Markdown (MyST); the API
reference comes from the docstrings (autodoc); every code block of a guide is
run during the build and the gallery's scripts are run and their figures
embedded (``_ext/woven_docs.py``), so a failing example fails the build.
"""

import importlib.util
from pathlib import Path

import woven_nlp

project = "woven_nlp"
author = "woven_nlp contributors"
release = version = woven_nlp.__version__
copyright = "2026, woven_nlp contributors"

# No math extension: the formulas are written in Unicode, so the pages need
# nothing from the network (MathJax would be loaded from a CDN).
extensions = ["myst_parser", "sphinx.ext.autodoc"]
source_suffix = {".md": "markdown"}
root_doc = "index"
exclude_patterns = ["_build", "_generated/**/*.md", "Thumbs.db", ".DS_Store"]

myst_heading_anchors = 3

autodoc_member_order = "bysource"
autodoc_typehints = "description"
autodoc_default_options = {"members": True, "undoc-members": False}

html_theme = "alabaster"
html_title = "woven_nlp documentation"
html_static_path = []
html_theme_options = {"description": "woven-fabric mechanics, any single-layer weave, as one exact NLP",
                      "fixed_sidebar": True, "sidebar_width": "250px",
                      "show_powered_by": False, "page_width": "1140px"}
html_sidebars = {"**": ["about.html", "navigation.html", "searchbox.html"]}


# Pages whose code blocks are not run: generated reports (their command is a
# benchmark or the whole test suite) and the paper comparison, whose script
# the gallery runs in its quick mode; the API reference, whose examples are
# the docstrings' (checked by the tests of the code).
woven_examples_skip = ["verification", "benchmarks", "paper-results", "api"]
# The studies guide runs where the study module is (woven_nlp.study).
woven_examples_require = {"guides/studies": "woven_nlp.study"}


def setup(app):
    spec = importlib.util.spec_from_file_location(
        "woven_docs", Path(__file__).with_name("_ext") / "woven_docs.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.setup(app)
