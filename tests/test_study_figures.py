"""Tornado effects on tables worked out by hand: y = c_a a + c_b b."""

import itertools

import numpy as np
import pytest

from woven_nlp.study import StudyTable
from woven_nlp.study.figures import effects, plot_scatter_matrix, plot_tornado, unit

KEYS = ["warp.bending_stiffness_Nm2", "warp.tensile_modulus_Pa"]


def _table(a, b, statuses=None, ca=3.0, cb=-2.0):
    statuses = statuses or ["ok"] * len(a)
    rows = [[str(i), repr(float(x)), repr(float(w)), s, "", repr(float(ca * x + cb * w))]
            for i, (x, w, s) in enumerate(zip(a, b, statuses))]
    return StudyTable(["variant", *KEYS, "status", "reason", "y_m@20N"], rows)


def test_grid_effect_is_the_range_of_the_level_means():
    levels_a, levels_b = [1.0, 2.0, 4.0], [10.0, 20.0]
    a, b = zip(*itertools.product(levels_a, levels_b))
    eff = effects(_table(a, b), KEYS, "y_m@20N")
    mean = np.mean([3 * x - 2 * w for x, w in zip(a, b)])
    # the level means of y at a = 1 and 4: 3a − 2·mean(b); their distance to the mean of y
    assert eff[KEYS[0]] == pytest.approx((3 * 1 - 30 - mean, 3 * 4 - 30 - mean))
    assert eff[KEYS[1]][1] - eff[KEYS[1]][0] == pytest.approx(2 * 10)


def test_sampled_effect_is_one_sigma_through_the_plane_whatever_the_scales():
    """Keys of 1e-7 and 1e9 (the least-squares columns are standardised, else the
    small one falls below lstsq's cut-off): the plane is exact for a linear y, so the
    effect is c_j σ_j to rounding (y ~ 1, rounding ~1e-16 over 40 rows)."""
    rng = np.random.default_rng(0)
    a, b = 1e-7 * rng.random(40), 1e9 * rng.random(40)
    eff = effects(_table(a, b, ca=3e7, cb=-2e-9), KEYS, "y_m@20N")
    sa, sb = 3e7 * np.std(a, ddof=1), 2e-9 * np.std(b, ddof=1)
    assert eff[KEYS[0]] == pytest.approx((-sa, sa), rel=1e-9)
    assert eff[KEYS[1]] == pytest.approx((sb, -sb), rel=1e-9)


def test_failed_rows_are_left_out_and_figures_are_labelled_with_units():
    a, b = [1.0, 2.0, 3.0, 9.0], [1.0, 1.0, 1.0, 1.0]
    table = _table(a, b, ["ok", "ok", "ok", "failed"])
    assert effects(table, KEYS[:1], "y_m@20N")[KEYS[0]] == pytest.approx((-3.0, 3.0))
    assert unit("y_m@20N") == "m" and unit("secant_stiffness_N_per_m@5N") == "N/m"
    assert unit("warp.bending_stiffness_Nm2") == "N·m²" and unit("rest_crimp_warp") == "1"
    fig = plot_tornado(table, KEYS, ["y_m@20N"])
    assert fig.axes[0].get_xlabel() == "change in y_m@20N [m]"
    fig = plot_scatter_matrix(table, KEYS, ["y_m@20N"])
    assert fig.axes[0].get_ylabel() == "y_m@20N [m]"
    assert fig.axes[1].get_xlabel() == "warp.tensile_modulus_Pa [Pa]"
