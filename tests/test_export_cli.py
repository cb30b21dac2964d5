"""``woven-nlp export``: the files of each format read back strictly, their CSV columns
documented, and bad input refused with exit 2, one line and nothing written."""

from __future__ import annotations

import math
import tomllib

import pytest

import woven_nlp.export
from strict_csv import TEXT_COLUMNS, read_strict
from test_docs_columns import documented_columns, documented_files, match
from test_export_openradioss import read_rad
from woven_nlp.cli import main as cli
from woven_nlp import load_scene
from woven_nlp.scene import presets

CHEAP = ["--preset", "glass-case1", "--contact-points", "1", "--segments", "24",
         "--strain-max", "0.04"]
SHEAR_CSV = "shear_angle_deg,shear_stress_Pa\n0,0\n5,1800\n10,4100\n20,9800\n35,31000\n"
PNG = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def shear_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("data") / "shear.csv"
    path.write_text(SHEAR_CSV)
    return path


def _export(out, shear_file, fmt, grid, *extra):
    return cli.main(["export", *CHEAP, "--format", fmt, "--grid", str(grid), "--thickness-m",
                     "1e-3", "--shear-data", str(shear_file), "--out", str(out), *extra])


@pytest.fixture(scope="module")
def lsdyna_out(tmp_path_factory, shear_file):
    out = tmp_path_factory.mktemp("lsdyna")
    assert _export(out, shear_file, "lsdyna", 2, "--density-kg-m3", "400") == 0
    return out


def test_the_lsdyna_set_reads_back(lsdyna_out):
    assert {p.name for p in lsdyna_out.iterdir()} == {"fabric.k", "biaxial-map.csv",
                                                      "export.png", "scene.toml"}
    rows = read_strict(lsdyna_out / "biaxial-map.csv", TEXT_COLUMNS | {"point"})
    assert len(rows) == 4 + 2
    assert all(r["status"] in ("converged", "rest") and r["validity"] == "" for r in rows)
    assert [r["point"] for r in rows].count("uniaxial_weft") == 1
    scene = load_scene(lsdyna_out / "scene.toml")
    tomllib.loads((lsdyna_out / "scene.toml").read_text())
    assert scene == presets.get("glass-case1").with_values(
        {"contact.points": 1, "discretization.segments_per_half_wave": 24})
    assert (lsdyna_out / "export.png").read_bytes()[:8] == PNG
    deck = pytest.importorskip("ansys.dyna.core.lib.deck").Deck()
    deck.loads((lsdyna_out / "fabric.k").read_text())
    fmap = next(k for k in deck.all_keywords if type(k).__name__ == "MatFabricMap")
    assert (fmap.mid, fmap.ro) == (1, 400.0)
    text = (lsdyna_out / "fabric.k").read_text()
    assert "$ thickness t = 0.001 m" in text and "$ units: kg, m, s" in text


def test_the_openradioss_set_reads_back(tmp_path, shear_file):
    assert _export(tmp_path, shear_file, "openradioss", 2) == 0
    assert {p.name for p in tmp_path.iterdir()} == {"fabric.rad", "biaxial-map.csv",
                                                    "export.png", "scene.toml"}
    rad = read_rad((tmp_path / "fabric.rad").read_text())
    assert rad["mat"]["fct3"] in rad["funct"] and len(rad["misfit"]) == 6
    assert len(read_strict(tmp_path / "biaxial-map.csv", TEXT_COLUMNS | {"point"})) == 4 + 2


def test_the_maps_columns_and_the_export_files_are_documented(lsdyna_out):
    table = documented_columns()["biaxial-map.csv"]
    header = (lsdyna_out / "biaxial-map.csv").read_text().splitlines()[0].split(",")
    entries = {c: match(c, table) for c in header}
    assert None not in entries.values(), entries
    assert set(table) == set(entries.values())
    assert documented_files()["export"] == {"fabric.k", "fabric.rad", "biaxial-map.csv",
                                            "export.png", "scene.toml"}


BAD = [
    ([], "--thickness-m"),
    (["--thickness-m", "0"], "--thickness-m must be a positive length"),
    (["--thickness-m=-2e-3"], "--thickness-m must be a positive length"),
    (["--thickness-m", "nan"], "--thickness-m must be a positive length"),
    (["--thickness-m", "1e-3", "--strain-max", "1.5"], "--strain-max must be a strain in"),
    (["--thickness-m", "1e-3", "--strain-max", "0"], "--strain-max must be a strain in"),
    (["--thickness-m", "1e-3", "--grid", "1"], "--grid must be a whole number"),
    (["--thickness-m", "1e-3", "--density-kg-m3=-5"], "--density-kg-m3 must be"),
]


@pytest.mark.parametrize("args, message", BAD)
def test_bad_arguments_exit_2_one_line_nothing_written(tmp_path, capsys, shear_file, args,
                                                       message):
    out = tmp_path / "out"
    code = cli.main(["export", "--preset", "glass-case1", "--format", "lsdyna",
                     "--shear-data", str(shear_file), "--out", str(out), *args])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and message in err, err
    assert not out.exists()


@pytest.mark.parametrize("fmt, text, message", [
    ("lsdyna", None, "needs a shear curve (SXY, LCAB)"),
    ("openradioss", None, "LAW158 needs a shear curve (fct_ID3)"),
    ("lsdyna", "angle,stress\n0,0\n5,100\n", "the columns must be shear_angle_deg,shear_stress_Pa"),
    ("openradioss", "shear_angle_deg,shear_stress_Pa\n0,0\n5,100\n10,90\n",
     "shear_stress_Pa must increase strictly"),
    ("lsdyna", "shear_angle_deg,shear_stress_Pa\n0,0\n95,100\n", "must lie in [0, 90)"),
])
def test_a_missing_or_bad_shear_curve_exits_2_one_line_nothing_written(tmp_path, capsys, fmt,
                                                                       text, message):
    out, extra = tmp_path / "out", []
    if text is not None:
        (tmp_path / "s.csv").write_text(text)
        extra = ["--shear-data", str(tmp_path / "s.csv")]
    code = cli.main(["export", "--preset", "glass-case1", "--format", fmt, "--thickness-m",
                     "1e-3", "--out", str(out), *extra])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and message in err, err
    assert not out.exists()


def test_a_strain_range_the_fabric_does_not_reach_exits_2_and_keeps_the_earlier_files(
        tmp_path, capsys, monkeypatch, shear_file):
    """A map whose corner point found no equilibrium (as a sweep that stops there): the
    table curve through it cannot be written whole, so nothing is."""
    real = woven_nlp.export.biaxial_map

    def corner_unreached(*args, **kwargs):
        fabric = real(*args, **kwargs)
        row = next(r for r in fabric.rows if r["point"] == "grid" and r["i"] == r["j"] == 1)
        row.update(status="unreached: no converged equilibrium", stress_warp_Pa=math.nan,
                   stress_weft_Pa=math.nan)
        return fabric

    monkeypatch.setattr(woven_nlp.export, "biaxial_map", corner_unreached)
    (tmp_path / "fabric.k").write_text("the earlier deck\n")
    code = _export(tmp_path, shear_file, "lsdyna", 2)
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and "--strain-max 0.04" in err, err
    assert [p.name for p in tmp_path.iterdir()] == ["fabric.k"]
    assert (tmp_path / "fabric.k").read_text() == "the earlier deck\n"
