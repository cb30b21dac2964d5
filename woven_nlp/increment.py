"""One load increment as one Newton solve: the equilibrium and its Hertz patch together.

Along a load path the active set rarely changes (the contact closed, N > 0; the
compression bounds inactive, :mod:`woven_nlp.newton`). On it the equilibrium
and the semi-axes a = (a_warp, a_weft) of the Hertz patch are the roots of one
square system in z = (η, λ, a):

    ∇ₓ𝓛(x, λ; p(a)) = 0,    g(x; p(a)) = 0,                     𝓛 = f + λ g,
    ln u_i − ln(N Σk R_D(0, a_j², a_i²)) = 0,    i = warp, weft (j the other),

with N = −λ (newtons), the relative curvatures along each yarn
u_warp = 2/D_weft − max(κ_warp, 0), u_weft = 2/D_warp − max(κ_weft, 0), and Hertz's
conditions in Carlson's symmetric form (contact.hertz_relative_curvatures; the
same ellipse as contact.crossed_yarn_ellipse, smooth through the circle). κ is
the mean crimp curvature over the patch, θ(a)/a: for distributed contact the
model's own expression (a enters the energy through the patch layout); for
punctual contact θ interpolated linearly between segment midpoints
(chain.angle_at_arc), a being only reported (the system is then block
triangular). The compression unknowns are η = −ln(1 − ξ) as in newton.py, so no
Newton step crosses the Kawabata log limit.

Newton's method runs from the load-path predictor (Lagrange extrapolation of
the last three converged z, :mod:`woven_nlp.predictor`). Each step is one
compiled call (the residual, its Jacobian, the bordered KKT matrix, and one
sparse LU solve in AMD order); the residual check and the outputs are one call
each. Calls go through CasADi function buffers on preallocated arrays
(~0.3 µs a call instead of ~20 µs with argument conversion), so an increment
costs a few factorisations of a ~200 × 200 sparse matrix and little else.

A root is accepted only if it is a KKT point of the NLP at a consistent patch:
‖(∇ₓ𝓛, g)‖_∞ ≤ tol (IPOPT's tolerance, the same scaled NLP), |Hertz residual|
≤ PATCH_TOL (a relative error of a below ~PATCH_TOL), N > 0, every bounded
unknown strictly inside its bounds, a > 0 (punctual: a inside the reduced
half-wave), no folded segment. Otherwise :meth:`Problem.solve_consistent`
(IPOPT and the nested patch iteration) solves the increment.
"""

from __future__ import annotations

import time

import casadi as ca
import numpy as np

from .contact import hertz_relative_curvatures
from .energy import FORCE_UNIT_N, PARAMETERS
from .nlp import Solution
from .predictor import extrapolation_weights

#: Newton steps before the increment goes to the fallback.
MAX_STEPS = 12


def _bound(function: ca.Function, inputs: list[np.ndarray]):
    """``function`` evaluated on fixed arrays: (evaluate(), [output arrays]).

    The arrays are read and written in place (CasADi ``Function.buffer``); the
    caller keeps ``inputs`` alive and fills them before each call."""
    buffer, evaluate = function.buffer()
    for i, arr in enumerate(inputs):
        buffer.set_arg(i, memoryview(arr))
    outputs = [np.zeros(function.nnz_out(i)) for i in range(function.n_out())]
    for i, arr in enumerate(outputs):
        buffer.set_res(i, memoryview(arr))
    return buffer, evaluate, outputs


class IncrementNewton:
    """Joint Newton solve of (x, λ, a) at one load (module docstring)."""

    def __init__(self, problem, tol: float, patch_tol: float):
        m, sc = problem.model, problem.scene
        self.model, self.tol, self.patch_tol = m, tol, patch_tol
        self.distributed = problem.distributed
        x, p = m.x, m.p
        nx, unit = x.numel(), m.length_unit_m
        lam = ca.SX.sym("lam_g", 1)
        s = ca.SX.sym("a_scaled", 2)  # a / L
        a = unit * s
        ia = PARAMETERS.index("semi_axis_warp_m")
        p_a = ca.vertcat(p[:ia], a, p[ia + 2:]) if self.distributed else p
        lbx, ubx = np.asarray(m.lbx, float), np.asarray(m.ubx, float)
        self.log_limited = np.flatnonzero((lbx == 0.0) & (ubx < 1.0))
        y = ca.SX.sym("y", nx)
        x_of_y = ca.vertcat(*(-ca.expm1(-y[i]) if i in self.log_limited else y[i]
                              for i in range(nx)))

        kkt = ca.vertcat(ca.gradient(m.f + lam * m.g, x), m.g)
        kkt = ca.substitute(ca.substitute(kkt, p, p_a), x, x_of_y)
        kappa = self._curvatures(m, x, p, a)
        kappa = ca.substitute(ca.substitute(kappa, p, p_a), x, x_of_y)
        prm = dict(zip(PARAMETERS, ca.vertsplit(p)))
        u = ca.vertcat(2.0 / prm["weft.diameter_m"] - ca.fmax(kappa[0], 0.0),
                       2.0 / prm["warp.diameter_m"] - ca.fmax(kappa[1], 0.0))
        k_sum = sum((1.0 - y_.poisson_ratio**2) / (np.pi * y_.transverse_modulus_Pa)
                    for y_ in (sc.warp, sc.weft))
        force = -lam * FORCE_UNIT_N
        u_hertz = ca.vertcat(*hertz_relative_curvatures(force, k_sum, a[0], a[1]))
        hertz = ca.log(u) - ca.log(u_hertz)

        z = ca.vertcat(y, lam, s)
        residual = ca.vertcat(kkt, hertz)
        pattern = ca.jacobian(residual, z).sparsity()
        perm = np.asarray(pattern.unite(pattern.T).amd())  # AMD of the symmetrised pattern
        inv = np.argsort(perm)
        w = ca.SX.sym("w", z.numel())
        unpermute = [w[i] for i in inv]
        r_w = ca.substitute(residual, z, ca.vertcat(*unpermute))[list(perm)]
        self.perm, self.inv, self.nz = perm, inv, z.numel()
        self.nx = nx
        n_kkt = nx + 1

        # residual norms at w (KKT in the NLP's scaling, Hertz relative)
        r_unperm = r_w[list(inv)]
        check = ca.Function("increment_check", [w, p], [ca.vertcat(
            ca.norm_inf(r_unperm[:n_kkt]), ca.norm_inf(r_unperm[n_kkt:]))])
        # the Newton step −J⁻¹r (sparse LU with pivoting on the AMD-ordered unknowns)
        jac = ca.Function("increment_jacobian", [w, p], [r_w, ca.jacobian(r_w, w)])
        wm, pm = ca.MX.sym("w", w.numel()), ca.MX.sym("p", p.numel())
        r_m, j_m = jac(wm, pm)
        step = ca.Function("increment_step", [wm, pm], [-ca.solve(j_m, r_m, "csparse")])

        # outputs at the root: x, λ, a, f, the model's outputs, ∂𝓛/∂a, and one
        # admissibility number that is < 0 iff N > 0, every bound is strict and a > 0
        zs = ca.vertcat(*unpermute)
        x_w = ca.substitute(x_of_y, y, zs[:nx])
        lam_w, a_w = zs[nx], unit * zs[nx + 1:]
        p_w = ca.vertcat(p[:ia], a_w, p[ia + 2:]) if self.distributed else p
        values = ca.vertcat(*m.outputs.call([x_w, p_w, lam_w]))
        dlda = m.patch_derivative(x_w, p_w, lam_w) if self.distributed else ca.SX.zeros(2)
        limits = [lam_w, -a_w]
        lower, upper = np.flatnonzero(np.isfinite(lbx)), np.flatnonzero(np.isfinite(ubx))
        limits += [lbx[i] - x_w[i] for i in lower] + [x_w[i] - ubx[i] for i in upper]
        if not self.distributed:  # θ(a) is interpolated inside the reduced half-wave
            limits += [a_w[i] - self._last_midpoint[i] for i in range(2)]
        limits = ca.vertcat(*limits)
        f_w = ca.substitute(ca.substitute(m.f, p, p_w), x, x_w)
        outputs = ca.Function("increment_outputs", [w, p], [ca.vertcat(
            x_w, lam_w, a_w, f_w, values, dlda, ca.mmax(limits))])
        self.output_names = m.outputs.name_out()
        self._layout = {"x": slice(0, nx), "lam": nx, "a": slice(nx + 1, nx + 3),
                        "f": nx + 3, "values": slice(nx + 4, nx + 4 + len(self.output_names)),
                        "dlda": slice(nx + 4 + len(self.output_names),
                                      nx + 6 + len(self.output_names)),
                        "limit": nx + 6 + len(self.output_names)}

        self._w, self._p = np.zeros(self.nz), np.zeros(p.numel())
        self._check = _bound(check, [self._w, self._p])
        self._step = _bound(step, [self._w, self._p])
        self._out = _bound(outputs, [self._w, self._p])
        self.functions = {"check": check, "step": step, "outputs": outputs}

    def _curvatures(self, m, x, p, a):
        """κ(x, p, a) of both yarns: the model's patch curvature (distributed) or
        θ(a)/a with θ linear between the segment midpoints, θ = 0 on the crossing."""
        if self.distributed:
            return m.curvature(x, p)[0]
        kappa, last = [], []
        for i, name in enumerate(("angle_warp", "angle_weft")):
            l0 = m.reference_lengths(p)[i]
            mids = ca.vertcat(0.0, ca.cumsum(l0) - 0.5 * l0)
            nodes = ca.vertcat(0.0, x[m.slices[name]])
            kappa.append(ca.pw_lin(a[i], mids, nodes) / a[i])
            last.append(mids[-1])
        self._last_midpoint = last
        return ca.vertcat(*kappa)

    # ----------------------------------------------------------------- points
    def point(self, state) -> np.ndarray:
        """z of a converged state in the Newton's permuted order (cached on the state)."""
        if state.newton_point is None:
            x = np.array(state.solution.x, float)
            lim = self.log_limited
            x[lim] = -np.log1p(-x[lim])
            z = np.concatenate([x, np.ravel(state.solution.lam_g),
                                np.asarray(state.semi_axes, float) / self.model.length_unit_m])
            state.newton_point = z[self.perm]
        return state.newton_point

    def predicted(self, history, load) -> np.ndarray | None:
        """The extrapolated z at ``load``, or None if a state has no patch (a ≤ 0 or NaN)."""
        chosen, weights = extrapolation_weights(history, load)
        points = [self.point(c) for c in chosen]
        if not all(np.all(np.isfinite(c.semi_axes)) and np.all(c.semi_axes > 0) for c in chosen):
            return None
        z = points[0] * weights[0]
        for wi, zi in zip(weights[1:], points[1:]):
            z += wi * zi
        a = z[self.inv[self.nx + 1:]]
        if not np.all(a > 0):  # a patch extrapolated to ≤ 0 keeps the last state's size
            z[self.inv[self.nx + 1:]] = points[0][self.inv[self.nx + 1:]]
        return z

    # ----------------------------------------------------------------- solve
    def solve(self, p: np.ndarray, z0: np.ndarray):
        """Newton from z0 at p: (Solution, a, values vector, ∂𝓛/∂a, z) or None."""
        t0 = time.perf_counter()
        w, tol, patch_tol = self._w, self.tol, self.patch_tol
        w[:] = z0
        self._p[:] = p
        _, check, (norms,) = self._check
        _, step, (dw,) = self._step
        for steps in range(MAX_STEPS + 1):
            check()
            if norms[0] <= tol and norms[1] <= patch_tol:
                break
            if steps == MAX_STEPS or not (np.isfinite(norms[0]) and np.isfinite(norms[1])):
                return None
            try:
                step()
            except RuntimeError:  # a NaN in the Jacobian (e.g. no Hertz ellipse at this z)
                return None
            w += dw
        _, evaluate, (out,) = self._out
        evaluate()
        lay = self._layout
        if not out[lay["limit"]] < 0.0:  # N ≤ 0, a bound reached, a ≤ 0, or NaN
            return None
        x = out[lay["x"]].copy()
        lam_g = out[lay["lam"]:lay["lam"] + 1].copy()
        sol = Solution(x=x, lam_x=np.zeros(self.nx), lam_g=lam_g,
                       objective=float(out[lay["f"]]), success=True, status="Newton",
                       iterations=steps, seconds=time.perf_counter() - t0)
        return (sol, out[lay["a"]].copy(), out[lay["values"]].tolist(),
                out[lay["dlda"]].copy(), w.copy())
