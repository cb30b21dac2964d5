"""`woven-nlp sweep` of a shear scene: its files read back, its bad inputs refused."""

from __future__ import annotations

import math
import tomllib

import pytest

import woven_nlp.solve.factory
from strict_csv import read_strict
from test_docs_columns import RESULTS, _names, _tables
from woven_nlp.physics import shear_physics as sp
from woven_nlp.cli.main import main
from woven_nlp.results.sweep_result import COLUMNS
from woven_nlp.loading.shear_sweep import SHEAR_COLUMNS

FAST = ["--preset", "glass-case1", "--contact-points", "1", "--steps", "2", "--segments", "12"]
SHEAR = ["--set", "contact.friction_coefficient=0.3", "--set", "load.shear_angle_max_deg=15",
         "--set", "load.shear_steps=3"]
#: the shear columns that are nan without the inputs of shear_test
NAN_WITHOUT_TEST = ("shear_stress_Pa", "picture_frame_displacement_m", "picture_frame_force_N",
                    "bias_displacement_m", "bias_force_N")


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    out = tmp_path_factory.mktemp("shear") / "o"
    argv = ["sweep", *FAST, *SHEAR, "--set", "shear_test.bias_length_m=0.3", "--set",
            "shear_test.bias_width_m=0.1", "--out", str(out), "--quiet"]
    assert main(argv) == 0
    return out


def test_a_shear_sweep_writes_its_columns_and_figure(written):
    names = {p.name for p in written.iterdir()}
    assert {"sweep.csv", "sweep.png", "shear.png", "scene.toml"} <= names
    assert (written / "shear.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    rows = read_strict(written / "sweep.csv", allow_nan=NAN_WITHOUT_TEST)
    assert list(rows[0]) == list(COLUMNS) + list(SHEAR_COLUMNS)
    assert [r["shear_angle_deg"] for r in rows[-3:]] == pytest.approx([5.0, 10.0, 15.0])
    scene = tomllib.loads((written / "scene.toml").read_text())
    assert scene["load"]["shear_angle_max_deg"] == 15.0
    assert scene["shear_test"]["bias_width_m"] == 0.1
    # the bias columns are the forward form of the written torques
    shear = rows[-3:]
    u, force = sp.bias_extension([r["shear_torque_area_N_per_m"] for r in shear],
                                 [math.radians(r["shear_angle_deg"]) for r in shear], 0.3, 0.1)
    assert [r["bias_force_N"] for r in shear] == pytest.approx(list(force), rel=1e-12)
    assert [r["bias_displacement_m"] for r in shear] == pytest.approx(list(u), rel=1e-12)
    assert all(math.isnan(r["shear_stress_Pa"]) for r in rows)


def test_every_shear_column_is_documented_with_its_unit():
    rows = _tables(RESULTS.read_text())["Shear columns"]
    table = {name: unit for name_cell, unit, *_ in rows for name in _names(name_cell)}
    assert set(table) == set(SHEAR_COLUMNS)
    assert all(table.values())


@pytest.mark.parametrize("sets, key", [
    (["load.shear_angle_max_deg=20", "load.shear_steps=2"], "contact.friction_coefficient"),
    (["contact.friction_coefficient=0.3", "load.shear_angle_max_deg=90", "load.shear_steps=2"],
     "load.shear_angle_max_deg"),
    ([*SHEAR[1::2], "warp.width_m=2e-3"], "warp.width_m"),
    ([*SHEAR[1::2], "weft.lateral_C_m=1e-4"], "weft.lateral_K_m_per_N"),
    ([*SHEAR[1::2], "load.shear_steps=0"], "load.shear_steps"),
    ([*SHEAR[1::2], "warp.lateral_C_m=1e-4", "warp.lateral_K_m_per_N=2.0",
      "domain.kind='periodic-patch'", "weave.warp_count=4", "weave.weft_count=4"],
     "warp.lateral_C_m"),
])
def test_bad_shear_input_exits_2_with_one_line_and_writes_nothing(sets, key, tmp_path, capsys,
                                                                  monkeypatch):
    def no_build(*args, **kwargs):
        raise AssertionError("a model was built for a bad input")

    monkeypatch.setattr(woven_nlp.solve.factory, "build_unit_cell", no_build)
    out = tmp_path / "o"
    argv = ["sweep", *FAST, *sum((["--set", s] for s in sets), []), "--out", str(out), "--quiet"]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: ") and key in err[0], err
    assert not out.exists() or not any(out.iterdir())
