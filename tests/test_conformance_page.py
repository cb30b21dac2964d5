"""The conformance matrix (docs/conformance.md) is what the tests' markers declare, and
its vocabulary is closed: a marker with an unknown verb or scene kind is refused."""

import importlib.util
from pathlib import Path

import pytest

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "conformance_matrix.py"


def _script():
    spec = importlib.util.spec_from_file_location("conformance_matrix", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_page_is_up_to_date():
    assert _script().main(["--check"]) == 0, "run python scripts/conformance_matrix.py"


def test_every_verb_has_a_checked_scene_and_every_test_named_exists():
    cm = _script()
    cells = cm.declared()
    assert {verb for verb, _ in cells} == set(cm.VERBS)
    root = SCRIPT.parents[1]
    for tests in cells.values():
        for test in tests:
            path, name = test.split("::")
            assert f"def {name}(" in (root / path).read_text(encoding="utf-8"), test


@pytest.mark.parametrize("marker, message", [
    ('@pytest.mark.conformance("sweep", "triaxial")\ndef test_x():\n    pass\n', "triaxial"),
    ('@pytest.mark.conformance("swept", "unit cell")\ndef test_x():\n    pass\n', "verb"),
    ('@pytest.mark.conformance("sweep")\ndef test_x():\n    pass\n', "verb, scene"),
])
def test_a_marker_outside_the_vocabulary_is_refused(tmp_path, marker, message):
    cm = _script()
    (tmp_path / "test_bad.py").write_text("import pytest\n\n" + marker, encoding="utf-8")
    cm.ROOT = tmp_path
    with pytest.raises(cm.MarkerError, match=message):
        cm.declared(tmp_path)
