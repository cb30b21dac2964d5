"""Exact derivatives of the crossing's Hertz ellipse under shear and of its friction
torque (docs/model.md §14), for the sensitivities of the shear path.

The semi-axes a ≥ b of the ellipse at ψ = π/2 − γ solve Hertz's conditions in Carlson's
symmetric form (:func:`woven_nlp.physics.contact.hertz_relative_curvatures`) against the
eigenvalues 2A ≤ 2B of the contact tensor 𝒦 (:func:`woven_nlp.physics.shear_physics.contact_tensor`):

    R(a, b; z) = [N Σk R_D(0, b², a²) − 2A,  N Σk R_D(0, a², b²) − 2B] = 0,
    2A, 2B = ½ tr 𝒦 ∓ √(¼(𝒦₁₁ − 𝒦₂₂)² + 𝒦₁₂²),   Σk = Σ_f (1 − ν_f²)/(π E_f),

z = (N, D_wa, κ_wa, D_we, κ_we, E_wa, ν_wa, E_we, ν_we), so by the implicit function theorem
d(a, b)/dz = −R_(a,b)⁻¹ R_z (every term by CasADi's automatic differentiation: R_D has a
fixed number of duplication steps and no branches). The half-extents along the yarns,
a_f = √(a²(u_A·g_f)² + b²(u_B·g_f)²), u_B at the angle φ = ½ atan2(2𝒦₁₂, 𝒦₁₁ − 𝒦₂₂), are
then differentiated totally in z. The friction torque M_f = (3/8)μN·I(a, b), with
I = a𝓔(e) = ∫₀^{π/2} √(a² cos² t + b² sin² t) dt, has

    ∂I/∂b = (b/a)·Q,   ∂I/∂a = 𝓔 − (b/a)²·Q,   Q = (K − E)/e²

(homogeneity a I_a + b I_b = I; contact.complete_elliptic_integrals gives Q without
cancellation). The values (a, b) are those of :func:`woven_nlp.physics.shear_physics.shear_ellipse`
(the elliptic-integral route, which satisfies R = 0 to rounding).
"""

from __future__ import annotations

import math
from functools import lru_cache

import casadi as ca
import numpy as np

from woven_nlp.physics.contact import carlson_rd, complete_elliptic_integrals
from woven_nlp.physics.shear_physics import shear_ellipse

#: The arguments z of the sheared Hertz map, in this order (cell_sensitivity's _HERTZ_ARGS).
ARGS = ("force", "warp.diameter_m", "kappa_warp", "weft.diameter_m", "kappa_weft",
        "warp.transverse_modulus_Pa", "warp.poisson_ratio", "weft.transverse_modulus_Pa",
        "weft.poisson_ratio")


@lru_cache(maxsize=1)
def _functions() -> ca.Function:
    """(R, R_ab, R_z, extents, ∂extents/∂(a, b), ∂extents/∂z) of (a, b, z, γ)."""
    a, b, gam = ca.SX.sym("a"), ca.SX.sym("b"), ca.SX.sym("gamma")
    z = ca.SX.sym("z", len(ARGS))
    n, d_wa, k_wa, d_we, k_we, e_wa, nu_wa, e_we, nu_we = (z[i] for i in range(len(ARGS)))
    k_sum = (1 - nu_wa**2) / (ca.pi * e_wa) + (1 - nu_we**2) / (ca.pi * e_we)
    c, s = ca.cos(gam / 2), ca.sin(gam / 2)
    g = (ca.vertcat(c, s), ca.vertcat(s, c))
    nrm = (ca.vertcat(-s, c), ca.vertcat(-c, s))
    tensor = (-k_wa * g[0] @ g[0].T + (2 / d_wa) * nrm[0] @ nrm[0].T
              - k_we * g[1] @ g[1].T + (2 / d_we) * nrm[1] @ nrm[1].T)
    half_tr = 0.5 * (tensor[0, 0] + tensor[1, 1])
    root = ca.sqrt(0.25 * (tensor[0, 0] - tensor[1, 1]) ** 2 + tensor[0, 1] ** 2)
    res = ca.vertcat(n * k_sum * carlson_rd(0.0, b * b, a * a) - (half_tr - root),
                     n * k_sum * carlson_rd(0.0, a * a, b * b) - (half_tr + root))
    phi = 0.5 * ca.atan2(2 * tensor[0, 1], tensor[0, 0] - tensor[1, 1])
    minor = ca.vertcat(ca.cos(phi), ca.sin(phi))
    major = ca.vertcat(-minor[1], minor[0])
    ext = ca.vertcat(*(ca.sqrt((a * ca.dot(major, g_f)) ** 2 + (b * ca.dot(minor, g_f)) ** 2)
                       for g_f in g))
    ab = ca.vertcat(a, b)
    return ca.Function("sheared_hertz", [ab, z, gam],
                       [res, ca.jacobian(res, ab), ca.jacobian(res, z), ext,
                        ca.jacobian(ext, ab), ca.jacobian(ext, z)])


def sheared_ellipse_jacobian(args, shear_rad: float) -> tuple[np.ndarray, np.ndarray]:
    """(a, b, a_wa, a_we) [m] of the sheared ellipse at z = ``args`` (ARGS) and γ, and their
    exact Jacobian (4 × 9) in z (module docstring). ValueError where Hertz has no solution."""
    args = np.asarray(args, float)
    e = shear_ellipse(args[0], shear_rad, *args[1:])
    values = np.array([e.a, e.b, e.along_warp, e.along_weft])
    jac = np.zeros((4, len(ARGS)))
    if args[0] <= 0.0:
        return values, jac
    _, r_ab, r_z, _, x_ab, x_z = (np.asarray(v) for v in
                                  _functions()(values[:2], args, shear_rad))
    dab = -np.linalg.solve(r_ab, r_z)
    jac[:2] = dab
    jac[2:] = x_ab @ dab + x_z
    return values, jac


def hertz_residual(a_m: float, b_m: float, args, shear_rad: float) -> np.ndarray:
    """R(a, b; z) [1/m] of the module docstring (0 at the Hertz ellipse)."""
    return np.asarray(_functions()(np.array([a_m, b_m]), np.asarray(args, float),
                                   shear_rad)[0]).ravel()


def torque_integral(a_m: float, b_m: float) -> tuple[float, float, float]:
    """I = a𝓔(e) [m] of semi-axes a ≥ b and its partials (∂I/∂a, ∂I/∂b)."""
    if not a_m > 0.0:
        return 0.0, 0.0, 0.0
    k_prime = min(b_m / a_m, 1.0)
    if k_prime <= 0.0:
        return a_m, 1.0, 0.0
    _, big_e, q = complete_elliptic_integrals(k_prime)
    return a_m * big_e, big_e - k_prime**2 * q, k_prime * q


def friction_torque_derivative(mu: float, force_N: float, a_m: float, b_m: float,
                               d_mu, d_force, d_a, d_b) -> tuple[float, np.ndarray]:
    """M_f = (3/8)μN·I(a, b) [N·m] and its derivative from those of μ, N, a, b (arrays of
    one length, one entry per parameter)."""
    i, i_a, i_b = torque_integral(a_m, b_m)
    if force_N <= 0.0 or i == 0.0:
        return 0.0, np.zeros_like(np.asarray(d_mu, float))
    value = 0.375 * mu * force_N * i
    return value, 0.375 * (np.asarray(d_mu) * force_N * i + mu * np.asarray(d_force) * i
                           + mu * force_N * (i_a * np.asarray(d_a) + i_b * np.asarray(d_b)))


def lock_angle_derivative(width_m, spacing_m, stretch_other, d_width, d_spacing, d_stretch):
    """γ_c = arccos(x), x = w/(s·λ_other) [rad], and dγ_c = −x(dw/w − ds/s − dλ/λ)/√(1 − x²)
    (0 where x ≥ 1: no gap at rest, γ_c ≡ 0)."""
    x = width_m / (spacing_m * stretch_other)
    if x >= 1.0:
        return 0.0, np.zeros_like(np.asarray(d_width, float))
    dx = x * (np.asarray(d_width) / width_m - np.asarray(d_spacing) / spacing_m
              - np.asarray(d_stretch) / stretch_other)
    return math.acos(x), -dx / math.sqrt(1.0 - x * x)
