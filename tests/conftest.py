"""Fixtures shared by the tests: the docs built once per test session, and a folder of
this session for compiled code (woven_nlp.numerics.compiled_code), never the user's cache."""

import os

import pytest

from docs_build import DOCS, build_docs


@pytest.fixture(scope="session")
def built_docs(tmp_path_factory):
    """The HTML pages built from docs/ by the documented command (-W: warnings are errors)."""
    return build_docs(DOCS, tmp_path_factory.mktemp("docs") / "html")


@pytest.fixture(scope="session", autouse=True)
def compiled_code_cache(tmp_path_factory):
    """WOVEN_NLP_CACHE for this session (worker processes inherit it)."""
    before = os.environ.get("WOVEN_NLP_CACHE")
    os.environ["WOVEN_NLP_CACHE"] = str(tmp_path_factory.mktemp("compiled_code"))
    yield
    if before is None:
        os.environ.pop("WOVEN_NLP_CACHE", None)
    else:
        os.environ["WOVEN_NLP_CACHE"] = before
