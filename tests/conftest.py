"""Fixtures shared by the documentation tests: the docs built once per test session."""

import pytest

from docs_build import DOCS, build_docs


@pytest.fixture(scope="session")
def built_docs(tmp_path_factory):
    """The HTML pages built from docs/ by the documented command (-W: warnings are errors)."""
    return build_docs(DOCS, tmp_path_factory.mktemp("docs") / "html")
