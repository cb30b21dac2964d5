"""Bounded and strict inputs of the study and fit verbs: exit 2 with one line naming the
file and the field, before any build, nothing written (the earlier set intact).

Bounds: the variants a study makes (samples, a grid's product of levels), the
worker processes, the bytes of every file read (/dev/zero as a scene, a study
file, a table of variants, measured data), the fit's evaluations. Strictness:
no underscores in numbers (``1_0e1`` is not 100), NaN/inf or a misspelt word in
``[vary]``, an output named twice. A UTF-8 byte-order mark (Excel's "CSV UTF-8")
is read as if it were not there.
"""

import math
import os
from pathlib import Path

import pytest
from test_bad_inputs import _one_line_error, digest, earlier_set, no_build  # noqa: F401

from woven_nlp.cli.main import main
from woven_nlp.fitting.fit_data import read_curve
from woven_nlp.scene.schema import load_scene
from woven_nlp.study import load_study, variants
from woven_nlp.study.study_file import MAX_VARIANTS

GLASS = ["--preset", "glass-case1"]
DATA = "# yarn = warp\nforce_N,compression_m\n1.0,1e-5\n2.0,2e-5\n3.0,2.5e-5\n"
BASE = """[study]
scene = "glass-case1"
method = "{method}"
{head}
[vary]
{vary}
[outputs]
columns = {columns}
"""
ONE = '"warp.bending_stiffness_Nm2" = { values = [2.5e-7, 3.1e-7] }'
CORES = os.cpu_count() or 1


def study(vary=ONE, method="grid", head="", columns='["reaction_N"]'):
    return BASE.format(method=method, head=head, vary=vary, columns=columns)


#: file name -> text, written into the test's folder
FILES = {
    "study.toml": study(),
    "samples.toml": study(method="lhs", head=f"samples = {MAX_VARIANTS + 1}"),
    "samples-1e9.toml": study(method="lhs", head="samples = 1000000000"),
    "grid.toml": study(vary="\n".join(
        f'"{k}" = {{ values = {[1e-7 * (1 + i / 1000) for i in range(1000)]} }}'
        for k in ("warp.bending_stiffness_Nm2", "weft.bending_stiffness_Nm2",
                  "warp.tensile_modulus_Pa"))),
    "vary-nan.toml": study(vary='"warp.bending_stiffness_Nm2" = { values = [2.5e-7, nan] }'),
    "vary-inf.toml": study(vary='"warp.tensile_modulus_Pa" = { values = [inf] }'),
    "vary-domain.toml": study(vary='"domain.kind" = { values = ["unit-cell", "unit-cel"] }'),
    "vary-pattern.toml": study(vary='"weave.pattern" = { values = ["plain", "twil"] }'),
    "columns-twice.toml": study(columns='["reaction_N", "du_warp_m", "reaction_N"]'),
    "stiffness-twice.toml": study(columns='["du_warp_m"]\nat_load_N = [5.0]\n'
                                          'stiffness = ["secant", "secant"]'),
    "table-zero.toml": study(method="table", head='table = "/dev/zero"', vary=""),
    "table-underscore.toml": study(method="table", head='table = "underscore.csv"', vary=""),
    "table-nan.toml": study(method="table", head='table = "nan.csv"', vary=""),
    "underscore.csv": "warp.bending_stiffness_Nm2\n2.5e-7\n1_0e-7\n",
    "nan.csv": "warp.bending_stiffness_Nm2\n2.5e-7\nnan\n",
    "data.csv": DATA,
    "data-underscore.csv": DATA.replace("2.0,2e-5", "2.0,2_0e-6"),
    "data-underscore-load.csv": DATA.replace("3.0,2.5e-5", "1_0e1,2.5e-5"),
}
FIT = ["fit", *GLASS, "--param", "warp.kawabata_C_m"]
# (id, arguments before --out, text the one line must hold); {tmp} is the test's folder
CASES = [
    ("workers-huge", ["study", "{tmp}/study.toml", "--workers", "99999999999"],
     f"--workers must be from 1 to {4 * CORES}"),
    ("workers-1000", ["study", "{tmp}/study.toml", "--workers", "1000"],
     f"--workers must be from 1 to {4 * CORES} (4 × the {CORES} cores"),
    ("samples-over", ["study", "{tmp}/samples.toml"],
     f"study.samples must be an integer from 1 to {MAX_VARIANTS:_}"),
    ("samples-1e9", ["study", "{tmp}/samples-1e9.toml"], "(got 1000000000)"),
    ("grid-1000^3", ["study", "{tmp}/grid.toml"], "the grid has 1_000_000_000 variants"),
    ("study-dev-zero", ["study", "/dev/zero"], "study file '/dev/zero' is over 64 MiB"),
    ("scene-dev-zero", ["sweep", "/dev/zero"], "scene file '/dev/zero' is over 64 MiB"),
    ("table-dev-zero", ["study", "{tmp}/table-zero.toml"], "study.table '/dev/zero' is over"),
    ("data-dev-zero", [*FIT, "--data", "/dev/zero"], "data file '/dev/zero' is over 64 MiB"),
    ("vary-nan", ["study", "{tmp}/vary-nan.toml"],
     'vary."warp.bending_stiffness_Nm2".values[1] must be a finite number (got nan)'),
    ("vary-inf", ["study", "{tmp}/vary-inf.toml"],
     'vary."warp.tensile_modulus_Pa".values[0] must be a finite number (got inf)'),
    ("vary-domain", ["study", "{tmp}/vary-domain.toml"],
     "vary.\"domain.kind\".values[1]: unknown domain.kind 'unit-cel'"),
    ("vary-pattern", ["study", "{tmp}/vary-pattern.toml"],
     "vary.\"weave.pattern\".values[1]: weave.pattern = 'twil' is not a known weave"),
    ("table-underscore", ["study", "{tmp}/table-underscore.toml"],
     "underscore.csv' line 3, warp.bending_stiffness_Nm2: '1_0e-7' is not a number"),
    ("table-nan", ["study", "{tmp}/table-nan.toml"],
     "nan.csv' line 3, warp.bending_stiffness_Nm2 must be a finite number"),
    ("columns-twice", ["study", "{tmp}/columns-twice.toml"],
     "outputs.columns names 'reaction_N' twice"),
    ("stiffness-twice", ["study", "{tmp}/stiffness-twice.toml"],
     "outputs.stiffness names 'secant' twice"),
    ("max-evaluations-0", [*FIT, "--data", "{tmp}/data.csv", "--max-evaluations", "0"],
     "--max-evaluations must be >= 1 (got 0)"),
    ("max-evaluations-negative", [*FIT, "--data", "{tmp}/data.csv", "--max-evaluations", "-5"],
     "--max-evaluations must be >= 1 (got -5)"),
    ("data-underscore", [*FIT, "--data", "{tmp}/data-underscore.csv"],
     "data-underscore.csv: row 3, column compression_m: '2_0e-6' is not a number"),
    ("data-underscore-load", [*FIT, "--data", "{tmp}/data-underscore-load.csv"],
     "row 4, column force_N: '1_0e1' is not a number"),
]


@pytest.mark.parametrize("args, needle", [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_cli_refuses_before_any_work(tmp_path, earlier_set, no_build, capsys,  # noqa: F811
                                     args, needle):
    for name, text in FILES.items():
        (tmp_path / name).write_text(text)
    out = tmp_path / "o"
    out.mkdir()
    for p in earlier_set.iterdir():
        (out / p.name).write_bytes(p.read_bytes())
    before = digest(out)
    rc = main([a.replace("{tmp}", str(tmp_path)) for a in args] + ["--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 2, err
    _one_line_error(err, needle)
    assert digest(out) == before


def test_a_byte_order_mark_is_read_as_if_absent(tmp_path):
    """Excel's "CSV UTF-8" starts with EF BB BF: the same curve, study, table and scene."""
    bom = "\ufeff"
    for name, text in {"data.csv": DATA, "study.toml": study(),
                       "table.toml": study(method="table", head='table = "t.csv"', vary=""),
                       "t.csv": "warp.bending_stiffness_Nm2,weave.warp_spacing_m\n2.5e-7,1.4e-3\n",
                       "scene.toml": load_scene_text()}.items():
        (tmp_path / name).write_text(text, encoding="utf-8")
        (tmp_path / f"bom-{name}").write_text(bom + text, encoding="utf-8")
    (tmp_path / "bom-table.toml").write_text(bom + study(method="table", head='table = "bom-t.csv"',
                                                         vary=""), encoding="utf-8")
    assert (tmp_path / "bom-data.csv").read_bytes()[:3] == b"\xef\xbb\xbf"
    plain, marked = read_curve(tmp_path / "data.csv"), read_curve(tmp_path / "bom-data.csv")
    assert marked.load == plain.load == [1.0, 2.0, 3.0]
    assert marked.measured == plain.measured
    assert variants(load_study(tmp_path / "bom-study.toml")) == \
        variants(load_study(tmp_path / "study.toml"))
    table = variants(load_study(tmp_path / "bom-table.toml"))
    assert table == [{"warp.bending_stiffness_Nm2": 2.5e-7, "weave.warp_spacing_m": 1.4e-3}]
    assert load_scene(tmp_path / "bom-scene.toml") == load_scene(tmp_path / "scene.toml")


def load_scene_text() -> str:
    from woven_nlp.scene import presets

    return presets.get("pet").to_toml()


def test_plain_decimals_still_read(tmp_path):
    """The strict number reader takes every plain form: signs, a bare fraction, exponents."""
    text = "# yarn = warp\nforce_N,compression_m\n+1,.5e-5\n2.,1E-5\n3.25,2.5e-05\n"
    (tmp_path / "d.csv").write_text(text)
    curve = read_curve(tmp_path / "d.csv")
    assert curve.load == [1.0, 2.0, 3.25]
    assert curve.measured["compression_m"] == [0.5e-5, 1e-5, 2.5e-5]
    assert not any(math.isnan(v) for v in curve.load)


def test_a_grid_at_the_bound_is_accepted_without_building_its_variants(tmp_path):
    """10 × 10 × 10: a grid's size is the product of its levels, checked before the
    variants are made."""
    path = Path(tmp_path / "g.toml")
    path.write_text(study(vary="\n".join(
        f'"{k}" = {{ values = {[1e-7 * (1 + i / 10) for i in range(10)]} }}'
        for k in ("warp.bending_stiffness_Nm2", "weft.bending_stiffness_Nm2",
                  "warp.tensile_modulus_Pa"))))
    assert len(variants(load_study(path))) == 1000
