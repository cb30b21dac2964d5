"""Shear at several pretensions (woven_nlp.loading.shear_pretension): the curves equal separate shear
sweeps at those tensions, the coupling ratio is [N·a·𝓔](P)/[N·a·𝓔](0), and the CLI writes
shear-pretensions.csv (read back strictly) and a shear.png of one curve per tension."""

from __future__ import annotations

import math

import matplotlib.image
import numpy as np
import pytest
from scipy.special import ellipe

from strict_csv import read_strict
from woven_nlp.cli import main as cli
from woven_nlp.scene import presets
from woven_nlp.scene.schema import SceneError
from woven_nlp.loading.shear_pretension import PRETENSION_COLUMNS, check_tensions, pretension_sweeps
from woven_nlp.loading.shear_sweep import build_shear_problem, shear_sweep

SHEAR = {"contact.friction_coefficient": 0.3, "load.shear_angle_max_deg": 12.0,
         "load.shear_steps": 3}
CHEAP = {"contact.points": 1, "load.steps": 3, "discretization.segments_per_half_wave": 10,
         **SHEAR}
TENSIONS = (5.0, 20.0)


def _scene():
    return presets.get("glass-case1").with_values(CHEAP)


@pytest.fixture(scope="module")
def pre():
    return pretension_sweeps(_scene(), TENSIONS)


def test_curves_equal_separate_shear_sweeps_at_those_tensions(pre):
    assert pre.tensions_N == (0.0, 5.0, 20.0)
    for k, p in enumerate(pre.tensions_N):
        scene = _scene().with_values({"load.warp_max_N": p})
        alone = shear_sweep(scene, problem=build_shear_problem(scene))
        shear_rows = [r for r in alone.rows if r["shear_angle_deg"] != 0.0]
        mine = pre.shear_rows(k)
        assert len(mine) == len(shear_rows) == 3
        for a, b in zip(mine, shear_rows):
            assert a["load_warp_N"] == p and a["shear_angle_deg"] == b["shear_angle_deg"]
            for c in ("shear_force_N_per_m", "shear_torque_area_N_per_m", "reaction_N"):
                assert abs(a[c] - b[c]) <= 1e-10 * abs(b[c]), (p, c)


def test_coupling_ratio_is_that_of_n_a_e_and_rises_with_tension(pre):
    def nae(row):
        a, b = row["contact_major_m"], row["contact_minor_m"]
        return row["reaction_N"] * a * ellipe(1.0 - (b / a) ** 2)

    rest = pre.shear_rows(0)
    assert np.all(pre.coupling_ratio(0) == 1.0)
    last = np.ones(3)
    for k in (1, 2):
        ratio = pre.coupling_ratio(k)
        expected = [nae(r) / nae(r0) for r, r0 in zip(pre.shear_rows(k), rest)]
        assert np.allclose(ratio, expected, rtol=1e-12, atol=0)
        assert np.all(ratio > last)
        last = ratio


def test_cli_writes_the_pretension_csv_and_figure(tmp_path, pre, capsys):
    out = tmp_path / "run"
    argv = ["sweep", "--preset", "glass-case1", "--contact-points", "1", "--steps", "3",
            "--segments", "10", *sum((["--set", f"{k}={v}"] for k, v in SHEAR.items()), []),
            "--shear-pretensions", "20,5", "--out", str(out), "--quiet"]
    assert cli.main(argv) == 0
    rows = read_strict(out / "shear-pretensions.csv")
    assert list(rows[0]) == list(PRETENSION_COLUMNS)
    assert [r["load_warp_N"] for r in rows] == [0.0] * 3 + [5.0] * 3 + [20.0] * 3
    for got, want in zip(rows, pre.rows()):
        for c in PRETENSION_COLUMNS:
            if c != "validity":
                assert got[c] == pytest.approx(want[c], rel=1e-10, abs=0), c
    image = matplotlib.image.imread(out / "shear.png")
    assert image.shape[:2] == (round(8.8 * 110), round(11 * 110))  # 2 × 2 panels at 110 dpi


@pytest.mark.parametrize("value, words", [("5,x", "--shear-pretensions"),
                                          ("5,-1", "load.warp_max_N"),
                                          ("5,5", "given twice")])
def test_bad_pretensions_exit_2_with_one_line_and_nothing_written(tmp_path, capsys, value,
                                                                  words):
    out = tmp_path / "run"
    argv = ["sweep", "--preset", "glass-case1", "--contact-points", "1",
            *sum((["--set", f"{k}={v}"] for k, v in SHEAR.items()), []),
            "--shear-pretensions", value, "--out", str(out)]
    assert cli.main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert words in err and "\n" not in err
    assert not out.exists()


def test_pretensions_without_shear_are_refused(tmp_path, capsys):
    argv = ["sweep", "--preset", "glass-case1", "--shear-pretensions", "5",
            "--out", str(tmp_path / "run")]
    assert cli.main(argv) == 2
    assert "load.shear_angle_max_deg" in capsys.readouterr().err
    assert not (tmp_path / "run").exists()
    with pytest.raises(SceneError, match="one or more"):
        check_tensions([])
    assert check_tensions([3.0, math.pi]) == (0.0, 3.0, math.pi)
