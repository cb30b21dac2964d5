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
        self._solvers = {}

    def solve_function(self, columns=None, barrier: bool = False) -> ca.Function:
        """(x, p, λ_g, free, active[, σ]) ↦ (dx/dp, dλ_g/dp) in one compiled sparse solve.

        ``free`` (n_x) and ``active`` (n_g) are 0/1 masks: a bound-active variable's
        row and column of the KKT matrix become the identity and its right-hand
        side 0 (dx_ℬ/dp = 0), an inactive contact row likewise (dλ/dp = 0), so one
        Function with a fixed sparsity serves every active set. The matrix is
        factorised by sparse LU (CSparse) after a fill-reducing (AMD) permutation.
        ``barrier=True`` adds an input σ (n_x) added to the free diagonal of H: the
        Hessian of an interior-point barrier, for the derivative of IPOPT's own
        iterate. Built once per column selection and barrier flag.
        """
        key = None if columns is None else tuple(int(c) for c in columns)
        if (key, barrier) in self._solvers:
            return self._solvers[(key, barrier)]
        f = self.function
        nx, npar, ng = f.size1_in(0), f.size1_in(1), f.size1_in(2)
        x, p, lam = ca.MX.sym("x", nx), ca.MX.sym("p", npar), ca.MX.sym("lam_g", ng)
        free, act = ca.MX.sym("free", nx), ca.MX.sym("active", ng)
        h, jg, lxp, gp = f(x, p, lam)
        if key is not None:
            lxp, gp = lxp[:, list(key)], gp[:, list(key)]
        # masked blocks: diag(m) A diag(m') keeps the structural sparsity of A
        pf, pa = ca.diag(free), ca.diag(act)
        hm = ca.mtimes([pf, h, pf]) + ca.diag(1.0 - free)
        inputs = [x, p, lam, free, act]
        if barrier:
            sigma = ca.MX.sym("sigma", nx)
            hm = hm + ca.diag(free * sigma)
            inputs.append(sigma)
        jm = ca.mtimes([pa, jg, pf])
        k = ca.blockcat([[hm, jm.T], [jm, ca.diag(1.0 - act)]])
        rhs = -ca.vertcat(ca.mtimes(pf, lxp), ca.mtimes(pa, gp))
        perm = k.sparsity().amd()
        inv = np.argsort(perm)
        sol = ca.solve(k[perm, perm], rhs[perm, :], "csparse")[list(inv), :]
        names = ["x", "p", "lam_g", "free", "active"] + (["sigma"] if barrier else [])
        fn = ca.Function("kkt_sensitivity", inputs, [sol[:nx, :], sol[nx:, :]],
                         names, ["dx_dp", "dlam_g_dp"])
        self._solvers[(key, barrier)] = fn
        return fn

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

    def sensitivity(self, x, lam_x, lam_g, p, columns=None, gval=None,
                    barrier=None) -> Sensitivity:
        """dx/dp and dλ_g/dp at a solution, for the p entries ``columns`` (default all);
        ``barrier`` (n_x, optional): σ added to the Hessian's free diagonal."""
        x, lam_x, lam_g = (np.asarray(v, float).ravel() for v in (x, lam_x, lam_g))
        active_x, active_g, weak = self.active_sets(x, lam_x, lam_g, gval)
        args = [x, p, lam_g, (~active_x).astype(float), active_g.astype(float)]
        if barrier is not None:
            args.append(np.asarray(barrier, float))
        dx, dlam = self.solve_function(columns, barrier is not None)(*args)
        dx, dlam = np.asarray(dx), np.asarray(dlam)
        if not (np.all(np.isfinite(dx)) and np.all(np.isfinite(dlam))):
            raise np.linalg.LinAlgError("singular KKT matrix")
        return Sensitivity(dx, dlam, active_g, active_x, weak)


def lagrangian_gradient(model) -> ca.Function:
    """∇ₓ(f + λ_gᵀ g) of a model, from its expressions (no bound multipliers)."""
    lam = ca.SX.sym("lam_g", model.g.numel())
    grad = ca.gradient(model.f + ca.dot(lam, model.g), model.x)
    return ca.Function("grad_lagrangian", [model.x, model.p, lam], [grad],
                       ["x", "p", "lam_g"], ["grad"])
