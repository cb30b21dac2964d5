"""Rest state, patch-size consistency and per-scene results of a patch (MODEL.md §2, §3, §7).

Rest arc length S: S is a material constant of the woven fabric (MODEL.md
§2), the arc per half-wave whose load-free equilibrium has the scene's
spacings. In a uniform periodic fabric that is exactly the unit cell's
condition, so both patches take the unit cell's S (solved first, cheaply).
The periodic patch at P = 0 is then the unit cell repeated; the finite
patch's yarns end on the mid-plane at half-wave midpoints, their end pieces
carry S/2, and since the unit cell's half-wave is point-symmetric about its
midpoint (z = 0 there, no bending moment), the pinned ends reproduce the
unit cell exactly under uniform load. The finite patch departs from the
periodic patch only where the ends are not inflection points of the
periodic solution: under non-uniform loads, where the pin holds the end on
the mid-plane.

Patch-size consistency (distributed contact): every crossing c has its own
semi-axes a_c = (a_wa, a_we), made consistent with the Hertz ellipse of its
reaction and crimp curvatures, F_c(a) = a_Hertz(N_c(a), κ_c(a)) − a_c = 0.
The Jacobian is block-sparse, each crossing's F depending mostly on its own
a; the Newton uses, for every crossing, the 2 × 2 block of F_c along the
uniform change of all a_wa and of all a_we (two columns of the exact KKT
sensitivity, one sparse factorisation). The blocks are reused, across
iterates and increments, while each step cuts the residual tenfold (chord steps; the sparse
KKT factorisation is the expensive part), recomputed otherwise. Under
uniform load the blocks are exactly the unit cell's Newton Jacobian; either
way the iteration stops at the same ``Settings.patch_tol`` as the unit cell's.

Per-scene values (the CSV columns, results.COLUMNS): displacements, strains
and crimps are the mean over the yarns of a family (each for the whole yarn),
reaction, semi-axes and compressions the mean over crossings, contact area
the mean of π a b, energies and works the sum over the patch. Under uniform
load every yarn and crossing is alike and these equal the unit cell's.
"""

from __future__ import annotations

import logging
import math
import time

import casadi as ca
import numpy as np

from .contact import crossed_yarn_ellipse
from .energy import FORCE_UNIT_N
from .kkt import BOUND_ACTIVE_TOL, KKT, MULTIPLIER_ACTIVE_TOL
from .nlp import Solution, Solver
from .patch import PatchModel, build_patch, turning_at
from .patch_newton import PatchNewton
from .predictor import predicted_start
from .scene import Scene
from .state import Settings, State, SweepError, folded

log = logging.getLogger(__name__)

#: The patch Jacobian of the first iterate is reused (chord steps) while each step cuts the
#: residual at least by this factor; otherwise it is recomputed by the KKT sensitivity.
CHORD_RATE = 0.1


class PatchProblem:
    """A patch's model and solver, built once, plus its rest state (same interface as
    :class:`woven_nlp.loadpath.Problem` for :func:`woven_nlp.loadpath.sweep`)."""

    def __init__(self, scene: Scene, kind: str, cell, settings: Settings = Settings(),
                 reason: str = "", newton: bool = True, **ipopt_extra):
        """``cell``: the unit cell of the same scene under uniform load (its rest arc
        length S and rest state start the patch's, module docstring)."""
        t0 = time.perf_counter()
        self.scene, self.kind, self.reason = scene, kind, reason
        self.model: PatchModel = build_patch(scene, kind)
        self.settings, self._ipopt_extra = settings, ipopt_extra
        tol, patch_tol = settings.tol, settings.patch_tol
        self._solver = None  # IPOPT, built on first need (the fallback of the joint Newton)
        self._kkt = None
        self.newton = PatchNewton(self.model, tol, patch_tol) if newton else None
        self._kkt_p = None
        self._blocks = None  # patch Jacobian blocks, reused across iterates and increments
        self.cell = cell
        j, k = self.model.shape
        self.factors_warp = np.asarray(scene.load.warp_factors or [1.0] * k, float)
        self.factors_weft = np.asarray(scene.load.weft_factors or [1.0] * j, float)
        self.arc_lengths = np.zeros(2)
        self.rest_projection = np.zeros(k + j)
        self.build_seconds = time.perf_counter() - t0

    @property
    def kkt(self) -> KKT:
        """The KKT functions of the expanded patch (the stability check; built on first use)."""
        if self._kkt is None:
            self._kkt = KKT(self.model)
        return self._kkt

    @property
    def solver(self) -> Solver:
        """IPOPT on the expanded patch (warm-start only: every solve has a warm start)."""
        if self._solver is None:
            self._solver = Solver(self.model, tol=self.settings.tol, cold=False,
                                  **self._ipopt_extra)
        return self._solver

    @property
    def distributed(self) -> bool:
        return self.scene.contact.points > 1

    @property
    def crossings(self) -> int:
        j, k = self.model.shape
        return j * k

    def parameters(self, load_warp, load_weft, semi_axes, arc_lengths=None, targets=None):
        s = self.arc_lengths if arc_lengths is None else arc_lengths
        x0 = self.rest_projection if targets is None else targets
        a = semi_axes if self.distributed else np.zeros(2 * self.crossings)
        return self.model.parameter_vector(load_warp, load_weft, a, s, x0)

    def evaluate(self, sol: Solution, p) -> dict:
        out = self.model.outputs(x=sol.x, p=p, lam_g=sol.lam_g)
        return {k: (float(v) if v.numel() == 1 else np.asarray(v).ravel()) for k, v in out.items()}

    # ----------------------------------------------------------------- Hertz
    def _ellipses(self, force, kappa):
        """Semi-axes [vec a_wa; vec a_we] of every crossing (SweepError where none exists)."""
        sc, n = self.scene, self.crossings
        out = np.empty(2 * n)
        for c in range(n):
            try:
                out[c], out[n + c] = crossed_yarn_ellipse(
                    force[c], sc.warp.diameter_m, kappa[c], sc.weft.diameter_m, kappa[n + c],
                    sc.warp.transverse_modulus_Pa, sc.warp.poisson_ratio,
                    sc.weft.transverse_modulus_Pa, sc.weft.poisson_ratio)
            except ValueError as exc:
                raise SweepError(f"at N = {force[c]:.6g} N (crossing {c}): {exc}") from None
        return out

    def _punctual_curvatures(self, x, p, a):
        m = self.model
        views = m.unpack(x)
        l0_wa, l0_we = (np.asarray(v) for v in m.yarn_values(x, p))
        j, k = m.shape
        a_wa, a_we = a[:j * k].reshape(j, k, order="F"), a[j * k:].reshape(j, k, order="F")
        t_wa = np.column_stack([turning_at(views["angle_warp"][:, q], l0_wa[:, q], m.layout_warp,
                                           a_wa[:, q]) for q in range(k)])
        t_we = np.column_stack([turning_at(views["angle_weft"][:, q], l0_we[:, q], m.layout_weft,
                                           a_we[q, :]) for q in range(j)])
        return np.concatenate([(m.sign * t_wa).ravel(order="F"),
                               (-m.sign * t_we.T).ravel(order="F")])

    def _reported_axes(self, values, x, p, guess):
        """Punctual contact: the Hertz ellipse of each crossing, the fixed point
        a = a_Hertz(N, κ(a)) on floats (per-semi-axis secant steps, damped steps where the
        secant slope is unreliable), started from ``guess`` (the predicted semi-axes) when
        it is usable, else from the ellipse without crimp curvature."""
        n = np.maximum(values["reaction_N"], 0.0)
        if np.any(n == 0.0):
            raise SweepError("a contact opened (N = 0)")
        guess = np.asarray(guess, float)
        usable = guess.shape == (2 * self.crossings,) and np.all(np.isfinite(guess) & (guess > 0))
        a = guess if usable else self._ellipses(n, np.zeros(2 * self.crossings))
        prev = None
        for _ in range(200):
            new = self._ellipses(n, np.maximum(self._punctual_curvatures(x, p, a), 0.0))
            resid = new - a
            if np.all(np.abs(resid) <= self.settings.patch_tol * new):
                return new
            step = 0.5 * resid
            if prev is not None:
                # secant on each semi-axis where the slope of F(a) = a_Hertz − a is a
                # clear descent (F' < −0.1); the damped step elsewhere
                da, dr = a - prev[0], resid - prev[1]
                with np.errstate(divide="ignore", invalid="ignore"):
                    slope = np.where(da != 0.0, dr / da, 0.0)
                ok = np.isfinite(slope) & (slope < -0.1)
                step[ok] = -resid[ok] / slope[ok]
            prev = (a, resid)
            a = np.maximum(a + step, 0.5 * a)
        raise SweepError("the reported Hertz ellipses did not converge")

    def _sensitivity(self, sol: Solution, p):
        """dx/dā and dλ_g/dā along the two uniform directions, from one sparse KKT solve."""
        m = self.model
        if self._kkt_p is None:  # built on first use: punctual contact never needs it
            self._kkt_p = _parametric_derivatives(m)
        h_upper = self.solver.warm.get_function("nlp_hess_l")(sol.x, p, 1.0, sol.lam_g)
        h = h_upper + h_upper.T - ca.diag(ca.diag(h_upper))
        jg = self.solver.warm.get_function("nlp_jac_g")(sol.x, p)[1]
        lxp, gp = self._kkt_p(sol.x, p, sol.lam_g)
        near_lb = np.isfinite(m.lbx) & (sol.x - m.lbx <= BOUND_ACTIVE_TOL)
        near_ub = np.isfinite(m.ubx) & (m.ubx - sol.x <= BOUND_ACTIVE_TOL)
        free = (~(near_lb | near_ub)).astype(float)
        act = ((np.abs(sol.lam_g) > MULTIPLIER_ACTIVE_TOL) | (m.lbg == m.ubg)).astype(float)
        nx, ng = free.size, act.size
        pf = ca.DM(ca.Sparsity.diag(nx), free)
        pa = ca.DM(ca.Sparsity.diag(ng), act)
        kkt = ca.blockcat([[ca.mtimes([pf, h, pf]) + ca.DM(ca.Sparsity.diag(nx), 1.0 - free),
                            ca.mtimes([pf, jg.T, pa])],
                           [ca.mtimes([pa, jg, pf]), ca.DM(ca.Sparsity.diag(ng), 1.0 - act)]])
        rhs = -ca.vertcat(ca.mtimes(pf, lxp), ca.mtimes(pa, gp))
        # sparse LU on the AMD-permuted matrix (unpermuted, the fill makes it ~10× slower)
        perm = kkt.sparsity().amd()
        sol_ = np.zeros((nx + ng, 2))
        sol_[perm] = np.asarray(ca.solve(kkt[perm, perm], rhs[perm, :], "csparse"))
        return sol_[:nx], sol_[nx:]

    def patch_jacobian(self, sol: Solution, p, values, kappa, h) -> np.ndarray:
        """(n, 2, 2) blocks ∂F_c/∂(ā_wa, ā_we) along the uniform directions (module docstring):
        dN/dā and dθ/dā by the exact KKT sensitivity, ∂a_Hertz/∂N = a/(3N) exactly,
        ∂a_Hertz/∂κ by central differences of the closed form."""
        m, n = self.model, self.crossings
        force = values["reaction_N"]
        _, dk_dx, dk_da = m.curvature(sol.x, p)
        dx, dlam = self._sensitivity(sol, p)
        dn = -dlam[m.g_slices["gap"]] * FORCE_UNIT_N                     # (n, 2)
        dkap = np.asarray(ca.mtimes(dk_dx, ca.DM(dx))) + np.asarray(dk_da)  # (2n, 2)
        dh_dk = np.zeros((2 * n, 2))  # column i: d(a_wa, a_we)/d κ_i at each crossing
        floor = 2.0 / self.scene.warp.diameter_m
        for i in range(2):
            step = 1e-6 * np.maximum(np.abs(kappa[i * n:(i + 1) * n]), floor)
            kp, km = kappa.copy(), kappa.copy()
            kp[i * n:(i + 1) * n] += step
            km[i * n:(i + 1) * n] -= step
            dh_dk[:, i] = (self._ellipses(force, kp) - self._ellipses(force, km)) / np.tile(
                2 * step, 2)
        blocks = np.empty((n, 2, 2))
        for c in range(n):
            rows = [c, n + c]
            blocks[c] = (np.outer(h[rows] / (3.0 * force[c]), dn[c]) + dh_dk[rows] @ dkap[rows]
                         - np.eye(2))
        return blocks

    def patch_newton_step(self, sol: Solution, p, values, a, blocks=None):
        """Block-diagonal (quasi-)Newton step on F_c(a) = a_Hertz(N_c, κ_c) − a_c.

        ``blocks`` from an earlier iterate are reused (chord steps) when given; returns
        (residual, step, blocks)."""
        n = self.crossings
        kappa = np.asarray(self.model.curvature(sol.x, p)[0]).ravel()
        h = self._ellipses(values["reaction_N"], kappa)
        if blocks is None:
            blocks = self.patch_jacobian(sol, p, values, kappa, h)
        residual = h - a
        step = np.empty(2 * n)
        for c in range(n):
            rows = [c, n + c]
            try:
                step[rows] = -np.linalg.solve(blocks[c], residual[rows])
            except np.linalg.LinAlgError:
                step[rows] = 0.5 * residual[rows]
        return residual, step, blocks

    # ----------------------------------------------------------------- solves
    def solve_increment(self, load_warp, load_weft, history):
        """The next state at this load: the joint Newton solve of x, λ and every patch
        (woven_nlp.patch_newton) from the extrapolated path, else :meth:`solve_consistent`
        (IPOPT and the patch iteration) from the same extrapolation."""
        if self.newton is not None:
            # from the extrapolated path; failing that, from the last converged state (an
            # extrapolation can leave the Hertz conditions' domain)
            nt = self.newton
            state = self._newton_tries(load_warp, load_weft,
                                       (nt.predicted(history, load_warp), nt.point(history[-1])),
                                       nt.held_guess(history[-1].solution))
            if state is not None:
                return state.solution, state
        start_state, start_axes = predicted_start(history, load_warp)
        return self._polished(*self.solve_consistent(load_warp, load_weft, start_axes,
                                                     start_state))

    def solve_from(self, load_warp, load_weft, stable):
        """A solve at this load warm-started from ``stable`` alone (the bisection of the
        branch end, woven_nlp.stability): the joint Newton from it, which follows the
        branch (IPOPT's minimisation may jump to a bifurcated one), else the nested path."""
        if self.newton is not None:
            nt = self.newton
            state = self._newton_tries(load_warp, load_weft, (nt.point(stable),),
                                       nt.held_guess(stable.solution))
            if state is not None:
                return state.solution, state
        return self.solve_consistent(load_warp, load_weft, stable.semi_axes, stable)

    def _newton_tries(self, load_warp, load_weft, starts, last, arc_lengths=None,
                      targets=None):
        """The joint Newton from each start in turn, the compressions held that ``last``
        marks (the last state's bound pushed them); failing that, none held or those
        the start has at the limit (a compression saturating). A State, or None."""
        nt = self.newton
        for z0 in starts:
            if z0 is None:
                continue
            second = np.zeros_like(last) if last.any() else nt.near_limit(z0)
            for held in (last, second) if second.any() != last.any() else (last,):
                state = self._joint_newton(load_warp, load_weft, z0, arc_lengths, targets,
                                           held=held)
                if state is not None:
                    return state
        return None

    def _polished(self, sol, state, arc_lengths=None, targets=None):
        """A state of the nested path polished by the joint Newton from it: the exact KKT
        point, without IPOPT's barrier share (as the unit cell's active-set Newton)."""
        if state is None or self.newton is None or not np.all(state.semi_axes > 0.0):
            return sol, state
        nt = self.newton
        polished = self._newton_tries(state.load_warp, state.load_weft, (nt.point(state),),
                                      nt.held_guess(sol), arc_lengths, targets)
        if polished is None:
            return sol, state
        polished.iterations += state.iterations
        polished.patch_iterations = state.patch_iterations
        return polished.solution, polished

    def _joint_newton(self, load_warp, load_weft, z0, arc_lengths=None, targets=None,
                      held=None):
        """The joint Newton solve from z0 as a State, or None."""
        if z0 is None:
            return None
        p = self.parameters(load_warp, load_weft, np.zeros(2 * self.crossings), arc_lengths,
                            targets)
        found = self.newton.solve(p, z0, held)
        if found is None:
            return None
        sol, a, dlda, z = found
        values = self.evaluate(sol, self.parameters(load_warp, load_weft, a, arc_lengths,
                                                    targets))
        if folded(values):
            return None
        return State(load_warp, load_weft, a, sol, values, dlda, 1, sol.iterations,
                     sol.seconds, newton_point=z)

    def solve_consistent(self, load_warp, load_weft, a_start, warm, arc_lengths=None,
                         targets=None):
        """Solve at one load with every crossing's patch size consistent; None on failure."""
        a = np.array(a_start, dtype=float)
        x0, lam_x, lam_g = warm.solution.x, warm.solution.lam_x, warm.solution.lam_g
        iters, seconds = 0, 0.0
        blocks, last = self._blocks, np.inf
        for it in range(1, self.settings.max_patch_iterations + 1):
            p = self.parameters(load_warp, load_weft, a, arc_lengths, targets)
            sol = self.solver.solve(p, x0, lam_x, lam_g)
            iters += sol.iterations
            seconds += sol.seconds
            if not sol.success:
                return sol, None
            values = self.evaluate(sol, p)
            if folded(values):
                sol.success, sol.status = False, "Folded_Yarn"
                return sol, None
            x0, lam_x, lam_g = sol.x, sol.lam_x, sol.lam_g
            if not self.distributed:
                try:
                    a = self._reported_axes(values, sol.x, p, a)
                except SweepError as exc:
                    log.warning("no Hertz ellipse at P_warp = %.6g N: %s", load_warp, exc)
                    a = np.full(2 * self.crossings, np.nan)
                break
            if np.any(values["reaction_N"] <= 0.0):
                raise SweepError("a contact opened (N = 0): no Hertz patch to spread the "
                                 "reaction over; use punctual contact for this scene")
            try:
                residual, step, blocks = self.patch_newton_step(sol, p, values, a, blocks)
                size = np.max(np.abs(residual) / a)
                if size > CHORD_RATE * last and size > self.settings.patch_tol:
                    # the reused Jacobian no longer contracts well: refresh it
                    residual, step, blocks = self.patch_newton_step(sol, p, values, a)
                last = size
            except SweepError as exc:
                sol.success, sol.status = False, f"No_Hertz_Ellipse ({exc})"
                return sol, None
            self._blocks = blocks
            if np.all(np.abs(residual) <= self.settings.patch_tol * a):
                break
            a = np.maximum(a + step, 0.5 * a)
        else:
            sol.success, sol.status = False, "Patch_Size_Not_Consistent"
            return sol, None
        dlda = np.asarray(self.model.patch_derivative(sol.x, p, sol.lam_g)).ravel()
        if not self.distributed:
            dlda = np.zeros(2 * self.crossings)
        return sol, State(load_warp, load_weft, a, sol, values, dlda, it, iters, seconds)

    # ----------------------------------------------------------------- rest
    def solve_rest(self):
        """Rest state: the unit cell's S (module docstring), the patch solved at P = 0."""
        cell_rest = self.cell.solve_rest()
        self.arc_lengths = self.cell.arc_lengths.copy()
        j, k = self.model.shape
        sc = self.scene
        targets = np.concatenate([np.full(k, j * sc.weave.weft_spacing_m),
                                  np.full(j, k * sc.weave.warp_spacing_m)])
        a0 = np.repeat(np.asarray(cell_rest.semi_axes, float), self.crossings)
        state = None
        if self.newton is not None and np.all(a0 > 0.0):
            # the tiled cell with the cell's contact multipliers (the closures' are then
            # the first Newton step's, linear in them)
            lam_g = np.zeros(self.model.lbg.size)
            lam_g[self.model.g_slices["gap"]] = cell_rest.solution.lam_g[0]
            z0 = self.newton.start(self._tile_primal(cell_rest), lam_g, a0)
            state = self._joint_newton(0.0, 0.0, z0, self.arc_lengths, targets)
        if state is None:
            start = self._tile(cell_rest, a0, targets)
            sol, state = self._polished(*self.solve_consistent(
                0.0, 0.0, a0, start, self.arc_lengths, targets), self.arc_lengths, targets)
        if state is None:
            raise SweepError(f"rest state of the {self.kind}: IPOPT failed ({sol.status})")
        self.rest_projection = np.concatenate([state.values["projected_warp_m"],
                                               state.values["projected_weft_m"]])
        p = self.parameters(0.0, 0.0, state.semi_axes)
        state.values = self.evaluate(state.solution, p)
        return state

    def _tile(self, cell_state, semi_axes, targets):
        """Warm start of the rest state: the unit cell's rest half-wave repeated over every
        yarn, its contact and bound multipliers at every crossing, and the chain conditions'
        multipliers by least squares on the Lagrangian's stationarity."""
        m = self.model
        x = self._tile_primal(cell_state)
        cell = self.cell.model
        lam_x = np.zeros(x.size)
        lam_g = np.zeros(m.lbg.size)
        lam_g[m.g_slices["gap"]] = cell_state.solution.lam_g[0]
        if "compression" in cell.slices:
            cx = cell_state.solution.lam_x[cell.slices["compression"]]
            lam_x[m.slices["compression_warp"]] = cx[0]
            lam_x[m.slices["compression_weft"]] = cx[1]
        p = self.parameters(0.0, 0.0, semi_axes, self.arc_lengths, targets)
        grad = np.asarray(self.solver.warm.get_function("nlp_grad_f")(x, p)[1]).ravel()
        jac = self.solver.warm.get_function("nlp_jac_g")(x, p)[1]
        rest = np.flatnonzero(m.lbg == m.ubg)
        j_r = jac[list(rest), :]
        residual = grad + np.asarray(ca.mtimes(jac.T, ca.DM(lam_g))).ravel() + lam_x
        normal = ca.mtimes(j_r, j_r.T)
        lam_g[rest] = -np.asarray(ca.solve(normal, ca.mtimes(j_r, ca.DM(residual)),
                                           "csparse")).ravel()
        sol = Solution(x, lam_x, lam_g, 0.0, True, "tiled", 0, 0.0)
        return State(0.0, 0.0, semi_axes, sol, {}, np.zeros(0), 0, 0, 0.0)

    def _tile_primal(self, cell_state) -> np.ndarray:
        """The unit cell's rest half-wave repeated over every yarn."""
        cell, m = self.cell.model, self.model
        views = cell.unpack(cell_state.solution.x)
        odd = self.scene.discretization.segments_per_half_wave % 2
        j, k = m.shape
        x = np.zeros(m.x_mx.numel())

        def chain(theta_r, u_r, signs, layout):
            du_r = np.diff(np.concatenate([[0.0], u_r]))
            th_hw = np.concatenate([theta_r, theta_r[::-1][odd:]])
            du_hw = np.concatenate([du_r, du_r[::-1][odd:]])
            if layout.periodic:
                th = np.concatenate([s * th_hw for s in signs])
                du = np.tile(du_hw, len(signs))
            else:
                th = np.concatenate([-signs[0] * theta_r[::-1]]
                                    + [s * th_hw for s in signs[:-1]] + [signs[-1] * theta_r])
                du = np.concatenate([du_r[::-1]] + [du_hw] * (len(signs) - 1) + [du_r])
            return th, np.cumsum(du) / m.length_unit_m

        rise = {"warp": cell_state.values["rise_warp_m"], "weft": cell_state.values["rise_weft_m"]}
        for tag, count, signs_of in (("warp", k, lambda q: m.sign[:, q]),
                                     ("weft", j, lambda q: -m.sign[q, :])):
            layout = m.layout_warp if tag == "warp" else m.layout_weft
            ths, us, zs = [], [], []
            for q in range(count):
                s = signs_of(q)
                th, u = chain(views[f"angle_{tag}"], views[f"displacement_{tag}"], s, layout)
                ths.append(th)
                us.append(u)
                zs.append(0.5 * s * rise[tag] / m.length_unit_m)
            x[m.slices[f"angle_{tag}"]] = np.concatenate(ths)
            x[m.slices[f"displacement_{tag}"]] = np.concatenate(us)
            x[m.slices[f"height_{tag}"]] = np.concatenate(zs)
        if "compression" in views:
            x[m.slices["compression_warp"]] = views["compression"][0]
            x[m.slices["compression_weft"]] = views["compression"][1]
        return x

    # ----------------------------------------------------------------- results
    def row_values(self, state) -> dict:
        """The per-scene physics columns of results.COLUMNS (module docstring)."""
        v = state.values
        j, k = self.model.shape
        x0_wa, x0_we = self.rest_projection[:k], self.rest_projection[k:]
        n = self.crossings
        a, b = state.semi_axes[:n], state.semi_axes[n:]
        return {
            "du_warp_m": float(np.mean(v["du_warp_m"])),
            "du_warp_flex_m": float(np.mean(v["du_warp_flex_m"])),
            "du_warp_ext_m": float(np.mean(v["du_warp_ext_m"])),
            "du_weft_m": float(np.mean(v["du_weft_m"])),
            "du_weft_flex_m": float(np.mean(v["du_weft_flex_m"])),
            "du_weft_ext_m": float(np.mean(v["du_weft_ext_m"])),
            "strain_warp": float(np.mean(v["du_warp_m"] / x0_wa)),
            "strain_weft": float(np.mean(v["du_weft_m"] / x0_we)),
            "reaction_N": float(np.mean(v["reaction_N"])),
            "contact_a_m": float(np.mean(a)),
            "contact_b_m": float(np.mean(b)),
            "contact_area_m2": float(np.mean(math.pi * a * b)),
            "compression_warp_m": float(np.mean(v["compression_warp_m"])),
            "compression_weft_m": float(np.mean(v["compression_weft_m"])),
            "energy_bending_J": v["energy_bending_J"],
            "energy_extension_J": v["energy_extension_J"],
            "energy_compression_J": v["energy_compression_J"],
            "crimp_warp": float(np.mean(v["arc_warp_m"] / v["projected_warp_m"] - 1.0)),
            "crimp_weft": float(np.mean(v["arc_weft_m"] / v["projected_weft_m"] - 1.0)),
        }

    def work_increment(self, prev, state) -> tuple[float, float]:
        """Trapezoid increments of W_ext = Σ_yarns ∫ P dΔu and W_patch = Σ_c ∫ (∂𝓛/∂a) da."""
        v, pv = state.values, prev.values
        w = (0.5 * (state.load_warp + prev.load_warp) * np.dot(self.factors_warp,
                                                                v["du_warp_m"] - pv["du_warp_m"])
             + 0.5 * (state.load_weft + prev.load_weft) * np.dot(self.factors_weft,
                                                                  v["du_weft_m"] - pv["du_weft_m"]))
        wp = float(np.dot(0.5 * (state.dlda + prev.dlda), state.semi_axes - prev.semi_axes))
        return float(w), wp


def _parametric_derivatives(model: PatchModel) -> ca.Function:
    """The derivatives of ∇ₓ𝓛 and g along the two uniform semi-axis directions (the KKT
    matrix itself comes from the IPOPT solver's own Hessian and Jacobian functions)."""
    x, p, f, g = model.x, model.p, model.f, model.g
    lam = ca.SX.sym("lam_g", g.numel())
    lag = f + ca.dot(lam, g)
    grad = ca.gradient(lag, x)
    n_c = model.shape[0] * model.shape[1]
    start = model.p_slices["semi_axes"].start
    seed = np.zeros((p.numel(), 2))
    seed[start:start + n_c, 0] = 1.0
    seed[start + n_c:start + 2 * n_c, 1] = 1.0
    seed = ca.DM(seed)
    return ca.Function("patch_parametric", [x, p, lam],
                       [ca.jtimes(grad, p, seed), ca.jtimes(g, p, seed)],
                       ["x", "p", "lam_g"], ["Lxp", "gp"])
