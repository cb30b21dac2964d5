"""OpenRadioss's LAW158 re-implemented (woven_nlp.export.law158) against closed forms and
its own equations; its parameters calibrated to the biaxial map; the /MAT/LAW158 block
read back by a strict fixed-column reader, and the law of the read-back parameters
reproducing the map within the misfit the block reports."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from test_export_map import glass_map
from woven_nlp.export.biaxial import reached
from woven_nlp.export.law158 import Law158
from woven_nlp.export.law158_fit import calibrate
from woven_nlp.export.openradioss import rad_text
from woven_nlp.export.shear import read_shear

NUMBER = re.compile(r"\s*[+-]?(\d+(\.\d*)?|\.\d+)([eE][+-]?\d+)?\s*")
INTEGER = re.compile(r"\s*[+-]?\d+\s*")
WRITTEN = 1e-12  # 13 significant digits
SHEAR_CSV = ("shear_angle_deg,shear_stress_Pa\n"
             "0,0\n5,1800\n10,4100\n20,9800\n35,31000\n")


def _linear(slope):
    return (np.array([-1.0, 0.0, 1.0]), np.array([-slope, 0.0, slope]))


def test_with_stiff_flex_springs_the_balance_is_the_straight_fibre_closed_form():
    """FLEX = 0 and FLEX1, FLEX2 huge hold y = 0: σ = k (√(L² + H⁰²) − D⁰) L / √(L² + H⁰²)."""
    k = 2.0e8
    law = Law158(0.04, 0.09, 0.0, 1e22, 1e22, _linear(k), _linear(1.5 * k))
    e = np.array([0.0, 0.01, 0.03, -0.01])
    sc, st, y = law.solve(e, 0.5 * e)
    for s, strain, crimp, kk in ((sc, e, 0.04, k), (st, 0.5 * e, 0.09, 1.5 * k)):
        length, h0 = 1 + strain, math.sqrt((1 + crimp) ** 2 - 1)
        d = np.sqrt(length ** 2 + h0 ** 2)
        np.testing.assert_allclose(s, kk * (d - (1 + crimp)) * length / d, rtol=1e-9, atol=1e-3)
    assert np.max(np.abs(y)) < 1e-10


def test_the_solved_flex_strains_satisfy_the_routines_two_equations():
    f1 = (np.array([-0.1, 0.0, 0.02, 0.06]), np.array([-1e7, 0.0, 3e6, 1.4e7]))
    f2 = (np.array([-0.1, 0.0, 0.03, 0.06]), np.array([-2e7, 0.0, 2e6, 9e6]))
    law = Law158(0.05, 0.08, 4e6, 8e5, 5e5, f1, f2)
    ec, et = np.meshgrid([0.0, 0.01, 0.04], [-0.02, 0.0, 0.03])
    sc, st, (yc, yt) = law.solve(ec, et)
    hc0, ht0 = math.sqrt(1.05 ** 2 - 1), math.sqrt(1.08 ** 2 - 1)
    hc, ht = hc0 * (1 + yc), ht0 * (1 + yt)
    dc, dt = np.sqrt((1 + ec) ** 2 + hc ** 2), np.sqrt((1 + et) ** 2 + ht ** 2)

    def lin(fn, x):  # linear beyond the end segments, as OpenRadioss's VINTER2
        xs, ys = fn
        k = np.clip(np.searchsorted(xs, x) - 1, 0, len(xs) - 2)
        return ys[k] + (ys[k + 1] - ys[k]) / (xs[k + 1] - xs[k]) * (x - xs[k])

    fc, ft = lin(f1, dc - 1.05), lin(f2, dt - 1.08)
    shared = 4e6 * (hc0 * yc + ht0 * yt) / (hc0 + ht0)
    np.testing.assert_allclose(fc * hc / dc + 8e5 * np.log(1 + yc) + shared, 0, atol=1e-5)
    np.testing.assert_allclose(ft * ht / dt + 5e5 * np.log(1 + yt) + shared, 0, atol=1e-5)
    np.testing.assert_allclose(sc, fc * (1 + ec) / dc, rtol=1e-14)
    np.testing.assert_allclose(st, ft * (1 + et) / dt, rtol=1e-14)
    # the crimp interchange: a pulled warp flattens and lifts the weft's crimp, which
    # then pulls on a weft held at zero strain
    assert yc[1, 2] < 0 < yt[1, 2] and st[1, 2] > 0


@pytest.fixture(scope="module")
def fabric():
    return glass_map(3)


@pytest.fixture(scope="module")
def shear(tmp_path_factory):
    path = tmp_path_factory.mktemp("shear") / "shear.csv"
    path.write_text(SHEAR_CSV)
    return read_shear(path)


@pytest.fixture(scope="module")
def calibration(fabric):
    return calibrate(fabric)


def _field(line: str, a: int, b: int, pattern=NUMBER) -> float:
    cell = line[a:b]
    assert len(cell) == b - a and pattern.fullmatch(cell), f"columns {a + 1}-{b}: {line!r}"
    return float(cell)


def _blank(line: str, a: int, b: int) -> None:
    assert line[a:b].strip() == "", f"columns {a + 1}-{b} not blank: {line!r}"


def read_rad(text: str) -> dict:
    """A strict reader of the block: the radioss2023 columns of /MAT/LAW158 and /FUNCT,
    every field a number where the starter reads one, nothing beyond the last field."""
    lines = text.splitlines()
    assert lines[0] == "#RADIOSS STARTER"
    cards = [ln for ln in lines if not ln.startswith("#")]
    out, i = {"funct": {}}, 0
    while i < len(cards):
        head = cards[i].split("/")
        assert cards[i].startswith("/"), cards[i]
        if head[1:3] == ["MAT", "LAW158"]:
            c = cards[i + 2:i + 9]
            widths = [20, 100, 40, 40, 40, 40, 20]
            assert all(len(ln) <= w for ln, w in zip(c, widths)), c
            mat = {"id": int(head[3]), "title": cards[i + 1], "rho": _field(c[0], 0, 20)}
            mat |= dict(zip(("s1", "s2", "flex", "flex1", "flex2"),
                            (_field(c[1], 20 * k, 20 * k + 20) for k in range(5))))
            mat["zero_stress"] = _field(c[2], 0, 20)
            _blank(c[2], 20, 30)
            mat["sensor"] = int(_field(c[2], 30, 40, INTEGER))
            for k, ln in enumerate(c[3:6], start=1):
                mat[f"fct{k}"] = int(_field(ln, 0, 10, INTEGER))
                _blank(ln, 10, 20)
                mat[f"fscale{k}"] = _field(ln, 20, 40)
            mat["fct4"], mat["fct5"] = (int(_field(c[6], a, a + 10, INTEGER)) for a in (0, 10))
            out["mat"], i = mat, i + 9
        elif head[1] == "FUNCT":
            j, points = i + 2, []
            while j < len(cards) and not cards[j].startswith("/"):
                assert len(cards[j]) <= 40, cards[j]
                points.append((_field(cards[j], 0, 20), _field(cards[j], 20, 40)))
                j += 1
            out["funct"][int(head[2])] = np.array(points).T
            i = j
        else:
            raise AssertionError(f"unexpected keyword {cards[i]!r}")
    out["misfit"] = {m[1]: float(m[2]) for m in
                     (re.match(r"#   (.+): (\S+) Pa \(", ln) for ln in lines) if m}
    return out


def test_the_block_reads_back_strictly_with_the_calibrated_values(fabric, calibration, shear):
    rad = read_rad(rad_text(fabric, calibration, shear, density_kg_m3=420.0))
    mat, law = rad["mat"], calibration.law
    assert (mat["id"], mat["rho"], mat["sensor"], mat["fct4"], mat["fct5"]) == (1, 420.0, 0, 0, 0)
    for key, value in (("s1", law.s1), ("s2", law.s2), ("flex", law.flex_Pa),
                       ("flex1", law.flex1_Pa), ("flex2", law.flex2_Pa)):
        assert mat[key] == pytest.approx(value, rel=WRITTEN) and mat[key] > 0
    assert [mat[f"fscale{k}"] for k in (1, 2, 3)] == [1.0, 1.0, 1.0]
    funct = rad["funct"]
    assert sorted(funct) == sorted([mat["fct1"], mat["fct2"], mat["fct3"]])
    for fid, fn in ((mat["fct1"], law.f1), (mat["fct2"], law.f2)):
        np.testing.assert_allclose(funct[fid], np.array(fn), rtol=WRITTEN, atol=1e-300)
    np.testing.assert_array_equal(funct[mat["fct3"]], [[0, 5, 10, 20, 35],
                                                       [0, 1800, 4100, 9800, 31000]])
    for x, y in funct.values():  # LAW158's starter takes strictly positive slopes only
        assert np.all(np.diff(x) > 0) and np.all(np.diff(y) / np.diff(x) > 0)
    assert len(rad["misfit"]) == 2 * len(fabric.strains) + 2


def test_the_read_back_law_reproduces_the_map_within_its_reported_misfit(fabric, calibration,
                                                                         shear):
    rad = read_rad(rad_text(fabric, calibration, shear))
    mat = rad["mat"]
    law = Law158(mat["s1"], mat["s2"], mat["flex"], mat["flex1"], mat["flex2"],
                 tuple(rad["funct"][mat["fct1"]]), tuple(rad["funct"][mat["fct2"]]))
    worst: dict[str, float] = {}
    for r in fabric.rows:
        if not reached(r):
            continue
        sc, st, _ = law.solve(r["strain_warp"], r["strain_weft"])
        if r["point"] == "grid":
            names = [(f"warp stress at weft strain {fabric.strains[r['j']]:g}", sc, "warp"),
                     (f"weft stress at warp strain {fabric.strains[r['i']]:g}", st, "weft")]
        else:
            fam = r["point"].split("_")[1]
            names = [(f"uniaxial {fam}: {fam} stress", sc if fam == "warp" else st, fam)]
        for name, value, fam in names:
            err = abs(float(value) - r[f"stress_{fam}_Pa"])
            worst[name] = max(worst.get(name, 0.0), err)
    assert set(worst) == set(rad["misfit"])
    for name, err in worst.items():
        assert err <= rad["misfit"][name] * (1 + 1e-6), name
    # and the fit is worth exporting: within 10 % of each curve's largest stress
    for name, err, rel in calibration.misfit:
        assert rel < 0.10, (name, rel)


def test_without_a_shear_curve_the_block_is_refused(fabric, calibration):
    with pytest.raises(ValueError, match="LAW158 needs a shear curve \\(fct_ID3\\)"):
        rad_text(fabric, calibration, None)
