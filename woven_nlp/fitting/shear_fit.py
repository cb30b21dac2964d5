"""μ from a measured shear curve, and the shear path's derivative in μ (docs/model.md §14).

Below locking, with laterally rigid sections, μ enters a shear sweep only through the
friction torque M_f = (3/8)·μ·N·a·𝓔(e): the state does not depend on μ, so on the loading
branch

    F_sh(γ; μ) = μ·F₁(γ),   F₁ = ∂F_sh/∂μ = F_sh(γ; 1),

exactly. A least-squares fit of μ to measured (γᵢ, Fᵢ) is then linear, with F₁ interpolated
linearly in γ on the sweep's shear rows:

    μ̂ = Σ Fᵢ F₁(γᵢ) / Σ F₁(γᵢ)²,   s² = Σ (Fᵢ − μ̂ F₁(γᵢ))² / (n − 1),
    se(μ̂) = s / √Σ F₁(γᵢ)²,   95 % interval μ̂ ± t₀.₉₇₅,ₙ₋₁·se.

Before locking the data fix only μ·N₀·r̄ (r̄ the footprint's load-weighted mean radius): the
fitted μ absorbs the error of the footprint.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import stats

from woven_nlp.scene.errors import SceneError
from woven_nlp.scene.schema import Scene
from woven_nlp.loading.shear_sweep import shear_sweep


@dataclass(frozen=True)
class FrictionFit:
    """The fitted μ, its standard error and 95 % interval, the residuals' RMS [N/m]."""

    mu: float
    std_error: float
    ci95: tuple[float, float]
    rms_N_per_m: float
    points: int


def friction_derivative(result) -> np.ndarray:
    """∂F_sh/∂μ [N/m] of every row of a shear sweep (exact below locking with laterally
    rigid sections: F_sh is linear in μ), = shear_torque_friction/(μ cos γ)."""
    mu = result.scene.contact.friction_coefficient
    if not mu > 0.0:
        raise SceneError("contact.friction_coefficient must be > 0 for ∂F_sh/∂μ = F_sh/μ")
    cos = np.cos(np.radians(result["shear_angle_deg"]))
    return result["shear_torque_friction_N_per_m"] / (mu * cos)


def unit_curve(scene: Scene, problem=None) -> tuple[np.ndarray, np.ndarray]:
    """(γ [rad], F₁ [N/m]) on the loading branch of the scene's shear sweep at μ = 1 (the
    tension end at γ = 0 left out: friction jumps to its value at 0⁺)."""
    unit = scene.with_values({"contact.friction_coefficient": 1.0})
    if problem is not None:
        problem.rebind(unit)
    result = shear_sweep(unit, problem=problem)
    result.raise_if_interrupted()
    if not result.complete:
        raise SceneError(f"load.shear_angle_max_deg: the shear sweep stopped ({result.stopped}); "
                         "fit on the range it reaches")
    sense = math.copysign(1.0, scene.load.shear_angle_max_deg)
    rows = [r for r in result.rows if r["shear_torque_friction_N_per_m"] * sense > 0.0]
    if any(r["lateral_force_warp_N_per_m"] > 0.0 or r["lateral_force_weft_N_per_m"] > 0.0
           for r in rows):
        raise SceneError("load.shear_angle_max_deg: the shear path reaches lateral contact, "
                         "where F_sh is no longer linear in μ; fit μ below the locking angle")
    gamma = np.radians([abs(r["shear_angle_deg"]) for r in rows])
    keep = np.concatenate([[True], np.diff(gamma) > 0.0])  # the loading branch
    return gamma[keep], np.array([abs(r["shear_force_N_per_m"]) for r in rows])[keep]


def fit_friction(scene: Scene, shear_angle_deg, shear_force_N_per_m, problem=None) -> FrictionFit:
    """Least-squares μ of measured normalised shear forces F_sh at |γ| (degrees) within the
    scene's shear path (module docstring)."""
    gamma_data = np.radians(np.abs(np.asarray(shear_angle_deg, float)))
    force = np.abs(np.asarray(shear_force_N_per_m, float))
    if gamma_data.shape != force.shape or gamma_data.size < 2:
        raise ValueError("a friction fit takes two or more (angle, force) pairs of equal count")
    if not (np.all(np.isfinite(gamma_data)) and np.all(np.isfinite(force))):
        raise ValueError("the measured angles and forces must be finite numbers")
    gamma, unit = unit_curve(scene, problem)
    if np.any(gamma_data < gamma[0]) or np.any(gamma_data > gamma[-1]):
        raise ValueError(f"measured angles must lie within the sweep's shear rows, "
                         f"{math.degrees(gamma[0]):.6g}° to {math.degrees(gamma[-1]):.6g}°")
    f1 = np.interp(gamma_data, gamma, unit)
    norm = float(np.dot(f1, f1))
    mu = float(np.dot(force, f1)) / norm
    resid = force - mu * f1
    n = force.size
    s2 = float(np.dot(resid, resid)) / (n - 1)
    se = math.sqrt(s2 / norm)
    half = float(stats.t.ppf(0.975, n - 1)) * se
    return FrictionFit(mu, se, (mu - half, mu + half), math.sqrt(float(np.mean(resid**2))), n)
