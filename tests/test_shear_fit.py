"""μ fitted to a shear curve, and ∂F_sh/∂μ, against central differences and a known μ."""

from __future__ import annotations

import numpy as np
import pytest

from woven_nlp.scene import presets
from woven_nlp.solve.factory import build_problem
from woven_nlp.scene.schema import SceneError
from woven_nlp.fitting.shear_fit import fit_friction, friction_derivative
from woven_nlp.loading.shear_sweep import shear_sweep

BASE = {"discretization.segments_per_half_wave": 12, "load.steps": 4, "load.warp_max_N": 10.0,
        "load.shear_angle_max_deg": 20.0, "load.shear_steps": 4}


def _scene(points, mu):
    return presets.get("glass-case1").with_values(
        BASE | {"contact.points": points, "contact.friction_coefficient": mu})


@pytest.fixture(scope="module")
def problems():
    return {pts: build_problem(_scene(pts, 0.3)) for pts in (1, 15)}


def _sweep(problems, points, mu):
    scene = _scene(points, mu)
    problems[points].rebind(scene)
    return shear_sweep(scene, problem=problems[points])


@pytest.mark.parametrize("points", [1, 15])
def test_derivative_in_mu_against_central_differences(problems, points):
    h = 1e-3
    up, down, mid = (_sweep(problems, points, mu) for mu in (0.3 + h, 0.3 - h, 0.3))
    central = (up["shear_force_N_per_m"] - down["shear_force_N_per_m"]) / (2 * h)
    exact = friction_derivative(mid)
    scale = np.max(np.abs(exact))
    assert scale > 0.0
    assert np.max(np.abs(central - exact)) <= 1e-6 * scale


def test_fit_recovers_mu_from_a_model_curve(problems):
    truth = _sweep(problems, 1, 0.37)
    rows = [r for r in truth.rows if r["shear_angle_deg"] > 0.0]
    angles = [r["shear_angle_deg"] for r in rows]
    forces = [r["shear_force_N_per_m"] for r in rows]
    fit = fit_friction(_scene(1, 0.3), angles, forces, problem=problems[1])
    assert abs(fit.mu - 0.37) <= 1e-6 * 0.37
    assert fit.std_error <= 1e-9 and fit.ci95[0] <= 0.37 <= fit.ci95[1]


def test_fit_interval_of_noisy_data_holds_the_true_mu(problems):
    truth = _sweep(problems, 1, 0.25)
    rows = [r for r in truth.rows if r["shear_angle_deg"] > 0.0]
    angles = np.array([r["shear_angle_deg"] for r in rows])
    clean = np.array([r["shear_force_N_per_m"] for r in rows])
    rng = np.random.default_rng(7)
    noise = 0.02 * np.mean(clean)
    hits = 0
    for _ in range(12):
        fit = fit_friction(_scene(1, 0.3), angles, clean + rng.normal(0.0, noise, clean.size),
                           problem=problems[1])
        hits += fit.ci95[0] <= 0.25 <= fit.ci95[1]
        # se = σ/√ΣF₁²: F₁ = clean/μ
        expected_se = noise / np.sqrt(np.sum((clean / 0.25) ** 2))
        assert 0.2 * expected_se < fit.std_error < 3.0 * expected_se
    assert hits >= 10  # 95 % intervals: 11.4 of 12 expected


def test_fit_refuses_angles_outside_the_sweep(problems):
    with pytest.raises(ValueError, match="within the sweep"):
        fit_friction(_scene(1, 0.3), [5.0, 30.0], [1.0, 2.0], problem=problems[1])


def test_fit_refuses_a_path_past_locking():
    scene = presets.get("glass-case1").with_values(BASE | {
        "contact.points": 1, "contact.friction_coefficient": 0.3, "load.warp_max_N": 0.0,
        "weave.warp_spacing_m": 3e-3, "weave.weft_spacing_m": 3e-3, "warp.width_m": 2.5e-3,
        "weft.width_m": 2.5e-3, "warp.lateral_C_m": 0.3e-3, "warp.lateral_K_m_per_N": 0.05,
        "weft.lateral_C_m": 0.3e-3, "weft.lateral_K_m_per_N": 0.05,
        "load.shear_angle_max_deg": 36.0})  # locking at arccos(2.5/3) = 33.6°
    with pytest.raises(SceneError, match="locking"):
        fit_friction(scene, [10.0, 20.0], [1.0, 2.0])
