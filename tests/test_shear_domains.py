"""Shear sweeps on patches: a periodic plain-weave patch is the unit cell under uniform load;
a 2/2 twill is not, and differs as its crossings' N·a·𝓔(e) do (docs/model.md §14)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.special import ellipe

from woven_nlp.scene import presets
from woven_nlp.loading.shear_sweep import shear_sweep

BASE = {"discretization.segments_per_half_wave": 6, "load.steps": 2, "load.warp_max_N": 10.0,
        "contact.points": 1, "contact.friction_coefficient": 0.3,
        "load.shear_angle_max_deg": 10.0, "load.shear_steps": 2,
        "weave.warp_count": 4, "weave.weft_count": 4,
        # unequal warp and weft spacings and yarns: a swapped family cannot hide
        "weave.warp_spacing_m": 1.3e-3, "weft.bending_stiffness_Nm2": 2.6e-7,
        "weft.diameter_m": 0.55e-3}
#: the shear columns a patch reports as means over its crossings, like the unit cell's
COMPARED = ("shear_force_N_per_m", "shear_torque_friction_N_per_m", "friction_torque_Nm",
            "contact_major_m", "contact_minor_m", "contact_a_m", "contact_b_m",
            "work_friction_J", "pk2_xy_N_per_m", "green_xy")


def _sweep(**values):
    scene = presets.get("glass-case1").with_values(BASE | values)
    result = shear_sweep(scene)
    assert result.complete, result.stopped
    return result


@pytest.fixture(scope="module")
def runs():
    return {"cell": _sweep(**{"domain.kind": "unit-cell"}),
            "plain": _sweep(**{"domain.kind": "periodic-patch"}),
            "twill": _sweep(**{"weave.pattern": "twill-2/2"})}


@pytest.mark.conformance("shear", "periodic patch")
def test_periodic_plain_patch_shears_as_the_unit_cell(runs):
    cell, patch = runs["cell"], runs["plain"]
    assert patch.domain == "periodic-patch" and len(patch.rows) == len(cell.rows)
    for a, b in zip(cell.rows, patch.rows):
        assert a["shear_angle_deg"] == b["shear_angle_deg"]
        for c in COMPARED:
            # the patch's tension state agrees with the cell's to ~1e-10 (its solver's tol)
            assert b[c] == pytest.approx(a[c], rel=1e-8, abs=1e-15), c


@pytest.mark.conformance("shear", "2/2 twill")
def test_twill_friction_follows_its_crossings_not_the_plain_cell(runs):
    twill, plain = runs["twill"], runs["plain"]
    assert twill.domain == "periodic-patch"
    # at the end of the tension path (γ = 0) the friction torque is the mean over the
    # crossings of (3/8)·μ·N·a·𝓔(e) of the state's own semi-axes (scipy's 𝓔)
    k = len(twill.rows) - 3
    state = twill.states[k]
    n = np.maximum(np.asarray(state.values["reaction_N"], float), 0.0)
    pairs = np.asarray(state.semi_axes, float).reshape(2, -1).T
    a, b = pairs.max(axis=1), pairs.min(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        torque = np.where(n > 0, 0.375 * 0.3 * n * a * ellipe(1.0 - (b / a) ** 2), 0.0)
    assert twill.rows[k]["friction_torque_Nm"] == pytest.approx(float(np.mean(torque)),
                                                                rel=1e-12)
    # the documented difference: the twill's crossings carry less force, so it shears with
    # a lower friction force than the plain weave, in the ratio of mean M_f
    for t, p in zip(twill.rows[k + 1:], plain.rows[k + 1:]):
        ratio = t["shear_torque_friction_N_per_m"] / p["shear_torque_friction_N_per_m"]
        assert ratio == pytest.approx(t["friction_torque_Nm"] / p["friction_torque_Nm"],
                                      rel=1e-12)
        assert ratio < 0.5
