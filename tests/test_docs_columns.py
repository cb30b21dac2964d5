"""Every file the woven-nlp verbs write, and every CSV column, is documented with its unit.

The columns are read back from files the verbs write (cheap scenes); the documented
ones from the tables of docs/guides/results.md, one table per CSV file under a
heading named after the file. A verb that writes files is one entry of VERBS.
"""

from __future__ import annotations

import csv
import re
from pathlib import Path

import pytest

from docs_build import DOCS, ROOT
from woven_nlp.cli import main as cli

RESULTS = DOCS / "guides" / "results.md"
CHEAP = ["--contact-points", "1", "--steps", "3", "--segments", "12"]
EXAMPLES = ROOT / "examples"

STUDY = """[study]
scene = "glass-case1"
method = "grid"
[set]
"contact.points" = 1
"load.steps" = 3
"discretization.segments_per_half_wave" = 12
[vary]
"warp.bending_stiffness_Nm2" = { values = [2.5e-7, 3.7e-7] }
[outputs]
columns = ["du_warp_m", "reaction_N"]
at_load_N = [20.0]
stiffness = ["secant", "tangent"]
rest_crimp = true
curves = true
"""


def _study_argv(folder: Path) -> list[str]:
    (folder / "in").mkdir()
    (folder / "in" / "study.toml").write_text(STUDY)
    return ["study", str(folder / "in" / "study.toml"), "--workers", "1", "--quiet"]


#: verb -> the command line (given a scratch folder) that writes its files into --out;
#: a verb is one entry here, its files and columns a table in the results guide.
VERBS = {
    "sweep": lambda _: ["sweep", "--preset", "glass-case1", *CHEAP, "--quiet"],
    "sensitivity": lambda _: ["sensitivity", "--preset", "pet", *CHEAP, "--param",
                              "warp.tensile_modulus_Pa", "--param", "weave.weft_spacing_m"],
    "fit": lambda _: ["fit", "--preset", "pet", "--contact-points", "1", "--segments", "12",
                      "--data", str(EXAMPLES / "pet-warp-compression.csv"),
                      "--param", "warp.kawabata_C_m", "--param", "warp.kawabata_K_m_per_N"],
}
if (Path(cli.__file__).parent / "study").is_dir():  # the study module of this checkout
    VERBS["study"] = _study_argv
#: files a verb writes only sometimes: without meshio, while a study runs or stopped, or
#: a shear sweep's figure (tests/test_shear_cli.py reads it back) and pretension curves
SOMETIMES = {"geometry.vtu", "study.journal.csv", "curves.journal.csv", "shear.png",
             "shear-pretensions.csv"}  # --shear-pretensions (tests/test_shear_pretension.py)
#: unit suffixes of column names and the unit they mean
SUFFIX_UNITS = {"_N": "N", "_m": "m", "_m2": "m²", "_J": "J", "_s": "s", "_Pa": "Pa",
                "_N_per_m": "N/m"}


def _tables(text: str) -> dict[str, list[list[str]]]:
    """{heading: rows of the first table under it}, cells stripped, header rows left out."""
    tables, heading, rows = {}, None, None
    for line in text.splitlines():
        if line.startswith("## "):
            heading, rows = line[3:].strip(), None
        elif line.startswith("|") and heading is not None:
            cells = [c.strip() for c in line.strip().strip("|").split("|")]
            if rows is None:
                rows = tables.setdefault(heading, [])
                continue  # the header row
            if not set("".join(cells)) <= set("-: "):
                rows.append(cells)
    return tables


def _names(cell: str) -> list[str]:
    return re.findall(r"`([^`]+)`", cell)


def documented_columns() -> dict[str, dict[str, str]]:
    """{file: {column or pattern: unit}} from the results guide."""
    return {heading: {name: unit for name_cell, unit, *_ in rows for name in _names(name_cell)}
            for heading, rows in _tables(RESULTS.read_text()).items() if heading.endswith(".csv")}


def documented_files() -> dict[str, set[str]]:
    """{verb: files} from the table of files."""
    out: dict[str, set[str]] = {}
    for verbs, files, *_ in _tables(RESULTS.read_text())["Files"]:
        for verb in _names(verbs):
            out.setdefault(verb, set()).update(_names(files))
    return out


def _pattern(name: str) -> re.Pattern:
    return re.compile("^" + re.sub(r"<[^>]+>", ".+", re.escape(name).replace(r"\<", "<")
                                   .replace(r"\>", ">")) + "$")


def _literal(pattern: str) -> int:
    return len(re.sub(r"<[^>]+>", "", pattern))


def match(column: str, documented: dict[str, str]) -> str | None:
    """The documented entry of a written column: its exact name, else the most specific
    pattern (the most literal characters); None if there is none, or a tie."""
    if column in documented:
        return column
    hits = sorted((d for d in documented if "<" in d and _pattern(d).match(column)),
                  key=_literal, reverse=True)
    if not hits or (len(hits) > 1 and _literal(hits[0]) == _literal(hits[1])):
        return None
    return hits[0]


@pytest.fixture(scope="module")
def written(tmp_path_factory) -> dict[str, Path]:
    out = {}
    for verb, argv in VERBS.items():
        scratch, folder = tmp_path_factory.mktemp(verb), tmp_path_factory.mktemp(verb)
        assert cli.main([*argv(scratch), "--out", str(folder)]) == 0, verb
        out[verb] = folder
    return out


def _header(path: Path) -> list[str]:
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh, strict=True))
    assert len(rows) >= 2, path
    assert all(len(r) == len(rows[0]) for r in rows), path
    return rows[0]


def test_every_written_file_is_in_the_table_of_files(written):
    files = documented_files()
    for verb, folder in written.items():
        names = {p.name for p in folder.iterdir()}
        assert names - files.get(verb, set()) == set(), verb
        assert files[verb] - names <= SOMETIMES, verb


def test_every_written_csv_column_is_documented_with_its_unit(written):
    documented = documented_columns()
    seen = set()
    for verb, folder in written.items():
        for path in sorted(folder.glob("*.csv")):
            assert path.name in documented, f"{path.name} of {verb} has no table"
            table = documented[path.name]
            header = _header(path)
            entries = {c: match(c, table) for c in header}
            assert [c for c, e in entries.items() if e is None] == [], path.name
            assert all(table[e] for e in entries.values()), path.name  # a unit for each
            unused = set(table) - set(entries.values())
            assert unused == set(), f"{path.name}: documented but not written: {unused}"
            seen.add(path.name)
    expected = {"sweep.csv", "sensitivity.csv", "fit.csv", "correlation.csv",
                "singular_values.csv"}
    assert seen == expected | ({"study.csv", "curves.csv"} if "study" in VERBS else set())


def test_the_documented_unit_of_a_column_agrees_with_its_name():
    for file, table in documented_columns().items():
        for name, unit in table.items():
            suffix = next((s for s in sorted(SUFFIX_UNITS, key=len, reverse=True)
                           if name.endswith(s) and "<" not in name), None)
            if suffix:
                assert unit == SUFFIX_UNITS[suffix], f"{file}: {name} documented in {unit}"


def test_the_comparison_catches_an_undocumented_column_and_prefers_the_specific_pattern():
    table = {"load_warp_N": "N", "d_<output>__d_<param>": "unit of the output"}
    assert match("d_strain_warp__d_warp.kawabata_C_m", table) == "d_<output>__d_<param>"
    assert match("load_weft_N", table) is None
    assert match("dln_strain_warp__dln_warp.kawabata_C_m", table) is None
    study = {"<key>": "the key's", "<column>@<P>N": "the column's",
             "secant_stiffness_N_per_m@<P>N": "N/m"}
    assert match("secant_stiffness_N_per_m@20N", study) == "secant_stiffness_N_per_m@<P>N"
    assert match("du_warp_m@20N", study) == "<column>@<P>N"
    assert match("weave.weft_spacing_m", study) == "<key>"
    assert match("x", {"<a>": "1", "<b>": "1"}) is None
