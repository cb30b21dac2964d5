"""The export's shear curve from the model's own shear sweep (woven_nlp.export.shear_model):
the SXY, LCAB and fct_ID3 points that the written decks read back to (ansys-dyna-core,
the strict fixed-column reader) are the shear sweep's rows of the same scene, converted
here from its base columns; a measured curve wins; no μ and no measured curve is refused;
a path that stops early or a curve that does not increase is refused, naming where."""

from __future__ import annotations

import math

import numpy as np
import pytest

from test_export_map import glass_scene
from test_export_openradioss import read_rad
from woven_nlp.cli import main as cli
from woven_nlp.export.shear import ShearCurve
from woven_nlp.export.shear_model import check_increasing
from woven_nlp.loading.shear_sweep import shear_sweep

WRITTEN = 1e-12  # 13 significant digits
THICKNESS_M = 0.5e-3
MU = 0.3
CHEAP = ["--preset", "glass-case1", "--contact-points", "1", "--segments", "24",
         "--steps", "4", "--grid", "2", "--strain-max", "0.04", "--thickness-m",
         str(THICKNESS_M), "--set", f"contact.friction_coefficient={MU}"]
MEASURED = "shear_angle_deg,shear_stress_Pa\n0,0\n5,1800\n10,4100\n20,9800\n35,31000\n"


def _expected(tension_N: float, angle_max_deg: float, steps: int,
              extra: dict | None = None) -> dict[str, np.ndarray]:
    """The shear sweep of glass-case1 (NR = 1, 24 segments) at ``tension_N`` per yarn in
    both families, γ to ``angle_max_deg`` in ``steps``; from its last tension row on,
    converted from the base columns: λ_f = 1 + ε_f, 2E_ab = λ_wa λ_we sin γ,
    S_ab = C_s/(λ_wa λ_we cos γ)/t, τ = C_s/t."""
    scene = glass_scene().with_values({
        "load.warp_max_N": tension_N, "load.biaxial_ratio": 1.0 if tension_N else 0.0,
        "load.steps": 4, "contact.friction_coefficient": MU,
        "load.shear_angle_max_deg": angle_max_deg, "load.shear_steps": steps, **(extra or {})})
    result = shear_sweep(scene, progress=False)
    assert result.complete
    rows = result.rows[-steps - 1:]
    assert rows[0]["shear_angle_deg"] == 0.0 and rows[1]["shear_angle_deg"] > 0.0
    col = {c: np.array([r[c] for r in rows]) for c in (
        "shear_angle_deg", "shear_torque_area_N_per_m", "strain_warp", "strain_weft")}
    gamma = np.radians(col["shear_angle_deg"])
    stretch = (1 + col["strain_warp"]) * (1 + col["strain_weft"])
    c_s = col["shear_torque_area_N_per_m"]
    return {"angle": col["shear_angle_deg"], "tau": c_s / THICKNESS_M, "rows": rows,
            "green": stretch * np.sin(gamma), "pk2": c_s / (stretch * np.cos(gamma)) / THICKNESS_M}


def _deck(path):
    deck = pytest.importorskip("ansys.dyna.core.lib.deck").Deck()
    deck.loads(path.read_text())
    kws = deck.all_keywords
    assert not [k for k in kws if isinstance(k, str)], "keywords the library did not parse"
    return kws


def _one_line(capsys) -> str:
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    return err


def test_the_lsdyna_deck_of_a_pretensioned_fabric_carries_the_model_shear_curve(tmp_path):
    """At 2 N per yarn the stretches are not 1: SXY is the sweep's S_ab against 2E_ab, not
    τ/cos γ against sin γ (which differ by λ_wa λ_we)."""
    assert cli.main(["export", *CHEAP, "--format", "lsdyna", "--shear-tension-N", "2",
                     "--shear-angle-max-deg", "10", "--shear-steps", "4",
                     "--out", str(tmp_path)]) == 0
    want = _expected(2.0, 10.0, 4)
    stretch = want["green"][1:] / np.sin(np.radians(want["angle"][1:]))
    assert np.all(stretch > 1.001)
    kws = _deck(tmp_path / "fabric.k")
    curves = {k.lcid: (k.curves["a1"].to_numpy(float), k.curves["o1"].to_numpy(float))
              for k in kws if type(k).__name__ == "DefineCurve"}
    for lcid in (301, 403):
        x, y = curves[lcid]
        np.testing.assert_allclose(x, want["green"], rtol=WRITTEN, atol=1e-300)
        np.testing.assert_allclose(y, want["pk2"], rtol=WRITTEN, atol=1e-300)
    fab = next(k for k in kws if type(k).__name__ == "MatFabric")
    assert (fab.lcab, fab.form) == (403, 14)
    assert fab.gab == pytest.approx(want["pk2"][1] / want["green"][1], rel=1e-8)
    text = (tmp_path / "fabric.k").read_text()
    assert "$ shear curve: the model's shear sweep of the scene 'glass-case1'" in text
    assert "both families pretensioned to 2.0 N per yarn" in text
    assert f"$ mu = {MU}; yarn widths warp 0.00058 m, weft 0.00058 m; NR = 1" in text
    assert "$ lateral law: none (laterally rigid sections)" in text


def test_a_shear_scene_without_shear_data_exports_the_load_free_curve_to_law158(
        tmp_path, capsys):
    """The scene's own shear keys set the path; the fabric is sheared load-free."""
    assert cli.main(["export", *CHEAP, "--format", "openradioss", "--set",
                     "load.shear_angle_max_deg=7.5", "--set", "load.shear_steps=3",
                     "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "the shear curve is the model's" in out and "the load-free fabric" in out
    rad = read_rad((tmp_path / "fabric.rad").read_text())
    x, y = rad["funct"][rad["mat"]["fct3"]]
    want = _expected(0.0, 7.5, 3)
    np.testing.assert_allclose(x, want["angle"], rtol=WRITTEN, atol=1e-300)
    np.testing.assert_allclose(y, want["tau"], rtol=WRITTEN, atol=1e-300)
    assert x[0] == y[0] == 0.0 and np.all(np.diff(y) > 0)
    # load-free: the stretches are 1, so τ is S_ab·cos γ exactly as for a measured curve
    np.testing.assert_allclose(want["green"], np.sin(np.radians(want["angle"])), rtol=1e-12)
    assert "# shear state: the load-free fabric (load.warp_max_N = 0, pure shear)" in \
        (tmp_path / "fabric.rad").read_text()


def test_a_measured_curve_wins_over_the_model(tmp_path, capsys):
    data = tmp_path / "shear.csv"
    data.write_text(MEASURED)
    out = tmp_path / "out"
    assert cli.main(["export", *CHEAP, "--format", "openradioss", "--shear-data", str(data),
                     "--out", str(out)]) == 0
    assert "--shear-data wins over the model's shear sweep" in capsys.readouterr().out
    rad = read_rad((out / "fabric.rad").read_text())
    np.testing.assert_array_equal(rad["funct"][rad["mat"]["fct3"]],
                                  [[0, 5, 10, 20, 35], [0, 1800, 4100, 9800, 31000]])
    text = (out / "fabric.rad").read_text()
    assert "--shear-data wins" in text and "mu = " not in text


@pytest.mark.parametrize("args, message", [
    (["--shear-angle-max-deg", "20"], "contact.friction_coefficient (μ) for the model's "
                                      "shear sweep, or a measured curve with --shear-data"),
    ([], "LAW158 needs a shear curve (fct_ID3)"),
])
def test_without_mu_and_without_shear_data_exit_2_one_line_nothing_written(tmp_path, capsys,
                                                                        args, message):
    out = tmp_path / "out"
    code = cli.main(["export", "--preset", "glass-case1", "--format", "openradioss",
                     "--thickness-m", "1e-3", *args, "--out", str(out)])
    err = _one_line(capsys)
    assert code == 2 and message in err, err
    assert not out.exists()


@pytest.mark.parametrize("args, message", [
    (["--shear-angle-max-deg", "90"], "--shear-angle-max-deg must lie in (0, 90) degrees"),
    (["--shear-angle-max-deg=-10"], "--shear-angle-max-deg must lie in (0, 90) degrees"),
    (["--shear-steps", "0"], "--shear-steps must be a whole number >= 1"),
    (["--shear-tension-N=-1"], "--shear-tension-N must be a tension >= 0 N"),
    # the load-free crossing of glass-case1 at NR = 1 loses its Hertz ellipse near 39°
    (["--shear-angle-max-deg", "45", "--shear-steps", "9"],
     "stops before γ = 45°: No_Hertz_Ellipse at γ = "),
])
def test_a_bad_shear_path_exits_2_one_line_nothing_written(tmp_path, capsys, args, message):
    out = tmp_path / "out"
    code = cli.main(["export", *CHEAP, "--format", "lsdyna", *args, "--out", str(out)])
    err = _one_line(capsys)
    assert code == 2 and message in err, err
    assert not out.exists()


LATERAL = {"warp.width_m": 1.3e-3, "weft.width_m": 1.3e-3, "warp.lateral_C_m": 0.1e-3,
           "warp.lateral_K_m_per_N": 0.05, "weft.lateral_C_m": 0.1e-3,
           "weft.lateral_K_m_per_N": 0.05}


def test_rows_past_locking_under_the_lateral_law_are_exported_flagged_and_said(tmp_path,
                                                                              capsys):
    """Wide yarns (1.3 mm at a 1.375 mm spacing) lock at arccos(1.3/1.375) ≈ 19°; under
    the in-plane Kawabata law the sweep goes on, its rows past locking flagged: the deck
    names the law and each flagged row, the command warns, the points are the sweep's."""
    sets = [a for k, v in LATERAL.items() for a in ("--set", f"{k}={v}")]
    assert cli.main(["export", *CHEAP, "--format", "lsdyna", *sets, "--shear-angle-max-deg",
                     "22.5", "--shear-steps", "3", "--out", str(tmp_path)]) == 0
    want = _expected(0.0, 22.5, 3, LATERAL)
    locked = [r["shear_angle_deg"] for r in want["rows"] if "laterally locked" in r["validity"]]
    assert locked == pytest.approx([22.5])
    assert want["rows"][-1]["shear_torque_lateral_N_per_m"] > 0
    out = capsys.readouterr().out
    assert "warning: a row of the model's shear curve is flagged at gamma = 22.5 deg: " \
           "laterally locked" in out
    text = (tmp_path / "fabric.k").read_text()
    assert "$ lateral law: warp C_lat = 0.0001 m, K_lat = 0.05 m/N; weft C_lat = 0.0001 m" in text
    assert "$ flagged at gamma = 22.5 deg: laterally locked" in text
    curve = next(k for k in _deck(tmp_path / "fabric.k")
                 if type(k).__name__ == "DefineCurve" and k.lcid == 301)
    np.testing.assert_allclose(curve.curves["a1"].to_numpy(float), want["green"], rtol=WRITTEN)
    np.testing.assert_allclose(curve.curves["o1"].to_numpy(float), want["pk2"], rtol=WRITTEN)


def _curve(angle_deg, tau, pk2):
    angle = np.asarray(angle_deg, float)
    return ShearCurve(angle, np.asarray(tau, float), np.sin(np.radians(angle)),
                      np.asarray(pk2, float), "a test curve", "tau", "pk2")


def test_a_curve_that_does_not_increase_is_refused_naming_the_angles():
    """τ on a plateau from 5° to 10° while S_ab still rises: LAW158 (τ) is refused there,
    LS-DYNA (S_ab) is not; a falling S_ab is refused for LS-DYNA."""
    plateau = _curve([0, 5, 10, 15], [0, 10, 10, 12], [0, 10.1, 10.2, 12.5])
    with pytest.raises(ValueError, match=r"from γ = 5° to 10° \(tau 10 to 10\).*drops no "
                                         r"point; lower --shear-angle-max-deg to 5"):
        check_increasing(plateau, "openradioss")
    check_increasing(plateau, "lsdyna")
    falling = _curve([0, 5, 10, 15], [0, 10, 11, 12], [0, 10.1, 11.2, 11.0])
    with pytest.raises(ValueError, match=r"from γ = 10° to 15° \(S_ab 11.2 to 11\)"):
        check_increasing(falling, "lsdyna")
    check_increasing(falling, "openradioss")
    assert math.isclose(plateau.green_strain[1], math.sin(math.radians(5)))
