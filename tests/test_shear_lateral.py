"""Lateral contact past locking with the in-plane Kawabata law (woven_nlp.loading.shear_lateral):
its columns against the law and the kinematics, its ledger, jamming (docs/model.md §14,
V3, V4, V6)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from woven_nlp.scene import presets
from woven_nlp.solve.factory import build_problem
from woven_nlp.loading.shear_sweep import build_shear_problem, shear_sweep

S = 3e-3  # spacing of both families [m]
W = S * math.cos(math.radians(45.0))  # width: locking at 45° at rest
C, K = 0.3e-3, 0.05
LAW = {"discretization.segments_per_half_wave": 12, "contact.friction_coefficient": 0.3,
       "contact.lateral_friction_coefficient": 0.2, "contact.points": 1,
       "weave.warp_spacing_m": S, "weave.weft_spacing_m": S, "warp.width_m": W,
       "weft.width_m": W, "load.warp_max_N": 0.0, "load.steps": 1,
       "warp.lateral_C_m": C, "warp.lateral_K_m_per_N": K,
       "weft.lateral_C_m": C, "weft.lateral_K_m_per_N": K}
JAM = math.degrees(math.acos((W - C) / S))  # 52.62° at rest


def _scene(angle, steps):
    return presets.get("glass-case1").with_values(
        LAW | {"load.shear_angle_max_deg": angle, "load.shear_steps": steps})


@pytest.fixture(scope="module")
def problem():
    return build_shear_problem(_scene(51.0, 17))


def _run(problem, angle, steps):
    scene = _scene(angle, steps)
    problem.rebind(scene.with_values({"load.biaxial_ratio": 1.0}))
    return shear_sweep(scene, problem=problem)


@pytest.fixture(scope="module")
def runs(problem):
    return {n: _run(problem, 51.0, n) for n in (17, 34)}


def test_lateral_columns_follow_the_law_and_the_kinematics(runs):
    rows = [r for r in runs[17].rows if r["lateral_force_warp_N_per_m"] > 0.0]
    assert len(rows) >= 2
    for r in rows:
        g = math.radians(r["shear_angle_deg"])
        lam_wa, lam_we = 1.0 + r["strain_warp"], 1.0 + r["strain_weft"]
        # δ_f = w_f − p_f with the written stretches: the fixed point is converged
        assert abs(r["lateral_compaction_warp_m"] - (W - S * lam_we * math.cos(g))) <= 1e-9 * C
        assert abs(r["lateral_compaction_weft_m"] - (W - S * lam_wa * math.cos(g))) <= 1e-9 * C
        q = [-math.log1p(-r[f"lateral_compaction_{f}_m"] / C) / K for f in ("warp", "weft")]
        assert r["lateral_force_warp_N_per_m"] == pytest.approx(q[0], rel=1e-12)
        assert r["lateral_force_weft_N_per_m"] == pytest.approx(q[1], rel=1e-12)
        elastic = q[0] * lam_we * math.sin(g) + q[1] * lam_wa * math.sin(g)
        assert r["shear_torque_lateral_N_per_m"] == pytest.approx(elastic, rel=1e-9)
        friction = 0.2 * (q[0] * lam_we + q[1] * lam_wa) * math.cos(g)
        assert r["shear_torque_lateral_friction_N_per_m"] == pytest.approx(friction, rel=1e-9)
        assert "laterally locked" in r["validity"]
        assert r["lateral_force_weft_N_per_m"] == pytest.approx(q[0], rel=1e-9)  # symmetric


def test_lateral_contact_starts_at_the_locking_angle_within_one_step(runs):
    rows = [r for r in runs[17].rows if r["shear_angle_deg"] > 0.0]
    first = next(i for i, r in enumerate(rows) if r["lateral_force_warp_N_per_m"] > 0.0)
    assert rows[first - 1]["shear_angle_deg"] <= 45.0 + 1e-9 < rows[first]["shear_angle_deg"]


def test_ledger_with_lateral_energy_closes_at_second_order(runs):
    misses = []
    for n in (17, 34):
        r = runs[n]
        u = r.total_energy_J + r["energy_lateral_J"]
        miss = (u - u[0]) - (r["work_external_J"] + r["work_patch_J"] + r["work_shear_elastic_J"])
        misses.append(abs(miss[-1]))
        assert misses[-1] <= 0.15 * (u[-1] - u[0])
        assert r["work_friction_J"][-1] > 0.0
    # the onset of contact at 45° lies on a row of both: the trapezoid is second order
    assert misses[0] / misses[1] == pytest.approx(4.0, rel=0.1)


def test_a_lateral_sweep_stops_before_jamming(problem):
    r = _run(problem, 70.0, 35)
    assert not r.complete
    last = r.rows[-1]
    lam = 1.0 + last["strain_weft"]
    jam = math.degrees(math.acos((W - C) / (S * lam)))
    assert 50.0 <= last["shear_angle_deg"] < jam
    assert last["lateral_compaction_warp_m"] < C
    assert np.all(np.diff(r["shear_torque_lateral_N_per_m"][-4:]) > 0.0)


def test_a_lateral_law_needs_the_weft_load_term():
    scene = _scene(51.0, 17)
    assert scene.load.biaxial_ratio == 0.0
    with pytest.raises(ValueError, match="build_shear_problem"):
        shear_sweep(scene, problem=build_problem(scene))
