"""scripts/verification_report.py: importable, its check list matches the tests, it renders."""

import ast
import importlib.util
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def load_script():
    spec = importlib.util.spec_from_file_location("verification_report",
                                                  ROOT / "scripts" / "verification_report.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up
    spec.loader.exec_module(module)
    return module


def test_every_physics_test_records_a_check_or_says_what_it_checks():
    report = load_script()
    found = report.physics_test_functions()
    assert "test_hard_cases.py" in found and "test_energy_consistency.py" in found
    for name in found:
        if name == Path(__file__).name:
            continue
        tree = ast.parse((ROOT / "tests" / "physics" / name).read_text())
        for fn in (n for n in tree.body if isinstance(n, ast.FunctionDef)
                   and n.name.startswith("test_")):
            args = [a.arg for a in fn.args.args]
            # the report lists each test by its records, else by its docstring
            assert "check" in args or ast.get_docstring(fn), f"{name}::{fn.name}"


def test_external_checks_exist_in_test_loadpath():
    report = load_script()
    tree = ast.parse((ROOT / "tests" / "test_loadpath.py").read_text())
    names = {n.name for n in tree.body if isinstance(n, ast.FunctionDef)}
    for nodeid in report.EXTERNAL:
        path, func = nodeid.split("::")
        assert path == "tests/test_loadpath.py" and func in names, nodeid


def test_render_lists_every_check_with_its_error_and_tolerance():
    report = load_script()
    rows = [report.Outcome("tests/physics/test_x.py::test_a", "passed",
                           [{"compared_with": "closed form |x|", "error": 1.5e-9,
                             "tolerance": 1e-8}]),
            report.Outcome("tests/test_loadpath.py::"
                           "test_path_independence_one_increment_equals_fifty[1]", "passed")]
    text = report.render(rows, 1.0)
    assert "| `test_a` | closed form \\|x\\| | 1.5e-09 | 1e-08 | passed |" in text
    assert "one increment 0 → 20 N vs fifty increments" in text
    assert "Do not edit by hand" in text
