"""Parametric sensitivity of a converged NLP solution from its KKT conditions.

At a solution (x*, λ*) of min f(x; p) s.t. g(x; p) ≥ 0, lbx ≤ x ≤ ubx with
the active set 𝒜 (contact conditions with a positive multiplier, bounds that
hold with equality), the implicit function theorem applied to

    ∇ₓ𝓛(x, λ; p) = 0,   g_𝒜(x; p) = 0,   x_ℬ = bound,     𝓛 = f + λᵀg

gives the solution's derivative with respect to p from one linear solve::

    [ H_FF   J_𝒜Fᵀ ] [ dx_F/dp ]     [ ∂²𝓛/∂x_F∂p ]
    [ J_𝒜F     0   ] [ dλ_𝒜/dp ] = − [  ∂g_𝒜/∂p   ],    dx_ℬ/dp = 0,

H the exact Hessian of the Lagrangian, J the constraint Jacobian, F the
free variables (CasADi gives every matrix exactly). It is valid where the
active set is strict: :meth:`KKT.sensitivity` reports the weakly active
entries (multiplier ≈ 0 on an active constraint or bound) so that callers
can say the derivative there is one-sided.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

#: A bound is active when the variable is within this distance (in x units) of it.
BOUND_ACTIVE_TOL = 1e-9
#: A contact condition is active when its multiplier exceeds this (in NLP force units).
MULTIPLIER_ACTIVE_TOL = 1e-9


@dataclass
class Sensitivity:
    dx_dp: np.ndarray        # (n_x, n_cols)
    dlam_g_dp: np.ndarray    # (n_g, n_cols)
    active_g: np.ndarray     # bool (n_g,)
    active_x: np.ndarray     # bool (n_x,)
    weakly_active: list[str]


class KKT:
    """The KKT matrices of a model as CasADi functions, built once."""

    def __init__(self, model):
        x, p, f, g = model.x, model.p, model.f, model.g
        lam = ca.SX.sym("lam_g", g.numel())
        lag = f + ca.dot(lam, g)
        hess = ca.hessian(lag, x)[0]
        grad = ca.gradient(lag, x)
        self.function = ca.Function(
            "kkt", [x, p, lam],
            [hess, ca.jacobian(g, x), ca.jacobian(grad, p), ca.jacobian(g, p)],
            ["x", "p", "lam_g"], ["H", "Jg", "Lxp", "gp"])
        self.lbx, self.ubx, self.lbg, self.ubg = model.lbx, model.ubx, model.lbg, model.ubg

    def active_sets(self, x, lam_x, lam_g, gval=None):
        near_lb = np.isfinite(self.lbx) & (x - self.lbx <= BOUND_ACTIVE_TOL)
        near_ub = np.isfinite(self.ubx) & (self.ubx - x <= BOUND_ACTIVE_TOL)
        active_x = near_lb | near_ub
        active_g = np.abs(lam_g) > MULTIPLIER_ACTIVE_TOL
        weak = []
        for i in np.flatnonzero(active_x):
            if abs(lam_x[i]) <= MULTIPLIER_ACTIVE_TOL:
                weak.append(f"x[{i}]")
        if gval is not None:
            on = np.abs(gval - self.lbg) <= BOUND_ACTIVE_TOL
            for i in np.flatnonzero(on & ~active_g):
                weak.append(f"g[{i}]")
        return active_x, active_g, weak

    def sensitivity(self, x, lam_x, lam_g, p, columns=None, gval=None) -> Sensitivity:
        """dx/dp and dλ_g/dp at a solution, for the p entries ``columns`` (default all)."""
        x, lam_x, lam_g = (np.asarray(v, float).ravel() for v in (x, lam_x, lam_g))
        h, jg, lxp, gp = (np.asarray(m) for m in self.function(x, p, lam_g))
        if columns is not None:
            lxp, gp = lxp[:, columns], gp[:, columns]
        active_x, active_g, weak = self.active_sets(x, lam_x, lam_g, gval)
        free = ~active_x
        nf, na = int(free.sum()), int(active_g.sum())
        k = np.zeros((nf + na, nf + na))
        k[:nf, :nf] = h[np.ix_(free, free)]
        k[:nf, nf:] = jg[np.ix_(active_g, free)].T
        k[nf:, :nf] = jg[np.ix_(active_g, free)]
        rhs = -np.vstack([lxp[free], gp[active_g]])
        sol = np.linalg.solve(k, rhs)
        dx = np.zeros((x.size, rhs.shape[1]))
        dx[free] = sol[:nf]
        dlam = np.zeros((lam_g.size, rhs.shape[1]))
        dlam[active_g] = sol[nf:]
        return Sensitivity(dx, dlam, active_g, active_x, weak)


def lagrangian_gradient(model) -> ca.Function:
    """∇ₓ(f + λ_gᵀ g) of a model, from its expressions (no bound multipliers)."""
    lam = ca.SX.sym("lam_g", model.g.numel())
    grad = ca.gradient(model.f + ca.dot(lam, model.g), model.x)
    return ca.Function("grad_lagrangian", [model.x, model.p, lam], [grad],
                       ["x", "p", "lam_g"], ["grad"])
