"""The load sweep: rest state, increments, patch-size consistency, step cutting.

1. Rest state (P = 0, MODEL.md §2): the rest arc lengths S_wa, S_we are
   found so that the load-free equilibrium has the scene's spacings,
   X_wa(S) = weft_spacing and X_we(S) = warp_spacing (secant iteration on S,
   the equilibrium solved at each iterate). The sinusoid of amplitude D/2 is
   only the starting guess; the first solve starts Newton's method
   (step 2) from it, accepted only where ∇²ₓ𝓛 is positive definite (a strict
   minimum, not a saddle), else from IPOPT's solution. S is then fixed for
   the whole sweep.
2. Increments P_wa = k·ΔP, P_we = α·P_wa, k = 1..steps. Each is one Newton
   solve of the KKT equations and the Hertz conditions of the patch together
   (:mod:`woven_nlp.increment`: unknowns x, the contact multiplier and the
   semi-axes a), started from the cubic extrapolation of the last four
   converged states, accepted only as a KKT point with the patch consistent
   to ``Settings.patch_tol`` and every bound strict, except the compressions that the
   last state's bound pushed (or predicted at the limit): those are held at
   the Kawabata limit ξ = 1 − ε and their multiplier must push.
3. Otherwise (e.g. where a compression first reaches the limit, or the
   contact opens): the nested path. The NLP at fixed a is solved by Newton's
   method on the closed-contact active set (:mod:`woven_nlp.newton`) or
   IPOPT, started from the quadratic extrapolation of the last three states
   (:mod:`woven_nlp.predictor`); for distributed contact (NR > 1) a is made
   consistent with the Hertz ellipse of the computed reaction and crimp
   curvature (MODEL.md §3) by Newton's method on a ← a_Hertz(N(a), κ(a))
   (exact KKT and Hertz derivatives), each re-solve from x + (dx/da)Δa,
   until |Δa| ≤ ``Settings.patch_tol``·a. Punctual contact reports the same fixed
   point at fixed x, solved by Newton's method on floats.
4. A failed increment is retried in halved steps (at most ``Settings.max_cuts``
   halvings); if it still fails the sweep stops, keeps every converged
   increment and names the load that failed and IPOPT's status.
5. Under compression (a negative tension) every increment is also checked by
   :mod:`woven_nlp.stability` (contact held, reduced Hessian positive
   definite); where the branch ends the sweep stops with that module's status
   and the critical load, bisected between the last admissible load and the
   first inadmissible one (``SweepResult.failed_load_N``).

The sweep is the same for every domain (:mod:`woven_nlp.domains`): the
unit cell's :class:`Problem` here, a patch's
:class:`woven_nlp.patch_problem.PatchProblem` with the same methods.

Works are integrated by the trapezoid rule over every converged state
(increments and sub-steps): W_ext = ∫ P dΔu over both yarn families and
W_patch = ∫ (∂𝓛/∂a) da (MODEL.md §6).
"""

from __future__ import annotations

import dataclasses
import logging
import math
import sys
import time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from . import stability
from .chain import sinusoid_angles, sinusoid_arc_length
from .contact import crossed_yarn_ellipse, hertz_jacobian
from .energy import FORCE_UNIT_N, PARAMETERS, UnitCell, build_unit_cell
from .kkt import KKT
from .kawabata import compression_from_force
from .limits import sweep_loads
from .increment import IncrementNewton
from .newton import ActiveSetNewton
from .nlp import DEFAULT_TOL, Solution, Solver
from .predictor import predicted_start
from .results import SweepResult, unit_cell_row
from .patch_problem import PatchProblem
from .weave_patch import WeavePatchProblem
from .weaves import is_plain, one_repeat
from .scene import Domain, Scene
from .state import Settings, State, SweepError, folded
from .topology import topology_key

log = logging.getLogger(__name__)

#: The parameters a sweep changes, in their order at the head of energy.PARAMETERS.
SWEEP_PARAMETERS = ("load_warp_N", "load_weft_N", "semi_axis_warp_m", "semi_axis_weft_m",
                    "arc_warp_m", "arc_weft_m", "rest_projection_warp_m",
                    "rest_projection_weft_m")
if PARAMETERS[:8] != SWEEP_PARAMETERS:  # Problem.parameters() fills p by position
    raise ImportError("energy.PARAMETERS must start with loadpath.SWEEP_PARAMETERS")

@dataclass
class Problem:
    """A scene's model and solver, built once, plus its rest state."""

    scene: Scene
    model: UnitCell
    solver: Solver
    arc_lengths: np.ndarray = field(default_factory=lambda: np.zeros(2))
    rest_projection: np.ndarray = field(default_factory=lambda: np.zeros(2))
    build_seconds: float = 0.0
    #: tolerances and iteration limits (one frozen object, woven_nlp.state.Settings)
    settings: Settings = field(default_factory=Settings)
    #: the active-set Newton fast path (woven_nlp.newton), IPOPT its fallback; None: IPOPT only
    newton: ActiveSetNewton | None = None
    #: the joint Newton solve of equilibrium and patch per increment (woven_nlp.increment)
    increment: IncrementNewton | None = None

    def __post_init__(self):
        self.kkt = KKT(self.model)
        self._held_increments: dict[tuple[int, ...], IncrementNewton] = {}
        self._a_columns = [PARAMETERS.index("semi_axis_warp_m"),
                           PARAMETERS.index("semi_axis_weft_m")]
        m = self.model
        x, p = ca.MX.sym("x", m.x.numel()), ca.MX.sym("p", m.p.numel())
        lam = ca.MX.sym("lam_g", m.g.numel())
        #: every named output in one vector (one call and one conversion per state)
        self._output_names = m.outputs.name_out()
        self._outputs = ca.Function("outputs_vector", [x, p, lam],
                                    [ca.vertcat(*m.outputs(x, p, lam))])
        self._patch_derivatives = None
        #: p with the scene's constants; parameters() fills the eight sweep entries
        self._p_constants = m.parameter_vector(**{k: 0.0 for k in SWEEP_PARAMETERS})
        #: the parameters the rest lengths depend on, and the last rest-length midpoints
        f = m.reference_lengths
        self._l0_params = sorted({int(c) for o in range(f.n_out())
                                  for c in f.jac_sparsity(o, 0).get_col()})
        self._midpoints = (None, None)

    # ----------------------------------------------------------------- reuse
    def rebind(self, scene: Scene) -> None:
        """Point this built problem at ``scene``, a variant of the same topology
        (:func:`woven_nlp.topology.topology_key` equal: only values read at solve time
        differ), so that one build serves every variant of a study. Resets the scene
        (also the model's, which fills p), the constant part of p and the rest state;
        the next ``sweep(scene, problem=self)`` solves the rest state afresh (the
        rest-length midpoints are cached by the values of p, so need no reset)."""
        if topology_key(scene) != topology_key(self.scene):
            raise ValueError(f"scene {scene.name!r} has another topology than the built "
                             f"problem of {self.scene.name!r}: build a problem for it")
        self.scene = self.model.scene = scene
        self._p_constants = self.model.parameter_vector(**{k: 0.0 for k in SWEEP_PARAMETERS})
        self.arc_lengths, self.rest_projection = np.zeros(2), np.zeros(2)

    def _patch_function(self) -> ca.Function:
        """(x, p, λ_g, free, active) ↦ (κ, dκ/da, dN/da, dx/da, dλ_g/da): the patch Newton's derivatives
        in one call (kkt.KKT.solve_function for dx/da and dλ/da; built on first use)."""
        if self._patch_derivatives is None:
            m = self.model
            x, p = ca.MX.sym("x", m.x.numel()), ca.MX.sym("p", m.p.numel())
            lam = ca.MX.sym("lam_g", m.g.numel())
            free, act = ca.MX.sym("free", m.x.numel()), ca.MX.sym("active", m.g.numel())
            kappa, dk_dx, dk_da = m.curvature(x, p)
            dx, dlam = self.kkt.solve_function(self._a_columns)(x, p, lam, free, act)
            self._patch_derivatives = ca.Function(
                "patch_derivatives", [x, p, lam, free, act],
                [kappa, ca.mtimes(dk_dx, dx) + dk_da, -dlam[0, :] * FORCE_UNIT_N, dx, dlam,
                 m.patch_derivative(x, p, lam)],
                ["x", "p", "lam_g", "free", "active"],
                ["kappa", "dkappa_da", "dN_da", "dx_da", "dlam_da", "dlda"])
        return self._patch_derivatives

    def _curvature_function(self) -> ca.Function:
        """(x, p, λ_g) ↦ (κ, ∂𝓛/∂a): the patch curvature and the patch derivative of the
        Lagrangian alone (a solve whose patch check needs no Newton step)."""
        m = self.model
        x, p = ca.MX.sym("x", m.x.numel()), ca.MX.sym("p", m.p.numel())
        lam = ca.MX.sym("lam_g", m.g.numel())
        return ca.Function("patch_curvature", [x, p, lam],
                           [m.curvature(x, p)[0], m.patch_derivative(x, p, lam)],
                           ["x", "p", "lam_g"], ["kappa", "dlda"])

    @property
    def distributed(self) -> bool:
        return self.scene.contact.points > 1

    def parameters(self, load_warp, load_weft, semi_axes, arc_lengths=None, targets=None):
        s = self.arc_lengths if arc_lengths is None else arc_lengths
        x0 = self.rest_projection if targets is None else targets
        a = semi_axes if self.distributed else (0.0, 0.0)
        p = self._p_constants.copy()
        p[:8] = (load_warp, load_weft, a[0], a[1], s[0], s[1], x0[0], x0[1])
        return p

    # ----------------------------------------------------------------- Hertz
    def _ellipse(self, force, kappa):
        sc = self.scene
        try:
            return np.array(crossed_yarn_ellipse(
                force, sc.warp.diameter_m, kappa[0], sc.weft.diameter_m, kappa[1],
                sc.warp.transverse_modulus_Pa, sc.warp.poisson_ratio,
                sc.weft.transverse_modulus_Pa, sc.weft.poisson_ratio))
        except ValueError as exc:
            raise SweepError(f"at N = {force:.6g} N: {exc}") from None

    def _ellipse_jacobian(self, force, kappa):
        """a_Hertz(N, κ) and its exact ∂a/∂κ (2 × 2), contact.hertz_jacobian."""
        sc = self.scene
        try:
            h, jac = hertz_jacobian(np.array([
                force, sc.warp.diameter_m, kappa[0], sc.weft.diameter_m, kappa[1],
                sc.warp.transverse_modulus_Pa, sc.warp.poisson_ratio,
                sc.weft.transverse_modulus_Pa, sc.weft.poisson_ratio]))
        except ValueError as exc:
            raise SweepError(f"at N = {force:.6g} N: {exc}") from None
        return h, jac[:, [2, 4]]

    def _crimp_curvatures(self, x, p, a):
        """Mean crimp curvature over the patch of each yarn, κ = θ(a)/a (chain.crimp_curvature).

        Positive when the yarn bends around the other one (a concave contact
        surface). Distributed contact: the model's expression at the NLP's a;
        punctual: the same definition on floats at the reported a.
        """
        if self.distributed:
            return np.asarray(self.model.curvature(x, p)[0]).ravel()
        return self._punctual_curvatures(x, p)(a)

    def _punctual_curvatures(self, x, p):
        """a ↦ κ(a) of a solved punctual state (the chain's angles evaluated once)."""
        curvature = self._punctual_curvature_slopes(x, p)
        return lambda a: curvature(a)[0]

    def _punctual_curvature_slopes(self, x, p):
        """a ↦ (κ(a), dκ/da) of a solved punctual state, κ = θ(a)/a with θ linear
        between segment midpoints (chain.angle_at_arc), dκ/da = (θ'(a) − κ)/a."""
        key = np.asarray(p, float).ravel()[self._l0_params].tobytes()
        if self._midpoints[0] != key:  # rest lengths change only with S (and a)
            mids = []
            for l0 in self.model.reference_lengths(p):
                l0 = np.asarray(l0, float).ravel()
                mids.append(np.concatenate([[0.0], np.cumsum(l0) - 0.5 * l0]))
            self._midpoints = (key, [(m, m.tolist()) for m in mids])
        views = self.model.unpack(x)
        nodes = [(m, m_list, [0.0] + views[name].tolist())
                 for (m, m_list), name in zip(self._midpoints[1], ("angle_warp", "angle_weft"))]

        def curvature(a):
            kappa, slope = [0.0, 0.0], [0.0, 0.0]
            for i, (mids, m, th) in enumerate(nodes):
                ai = float(a[i])
                if ai <= m[-1]:
                    j = min(max(int(np.searchsorted(mids, ai, side="right")) - 1, 0), len(m) - 2)
                    d_theta = (th[j + 1] - th[j]) / (m[j + 1] - m[j])
                    theta = th[j] + d_theta * (ai - m[j])
                else:
                    d_theta, theta = 0.0, th[-1]
                kappa[i] = theta / ai
                slope[i] = (d_theta - kappa[i]) / ai
            return np.array(kappa), np.array(slope)
        return curvature

    def hertz_semi_axes(self, values: dict, x: np.ndarray, p: np.ndarray,
                        guess: np.ndarray) -> np.ndarray:
        """Semi-axes (along warp, along weft) of the Hertz ellipse of a solved state.

        For distributed contact this is the map a ↦ a_Hertz(N(a), κ(a)) at the
        a the NLP was solved with; for punctual contact (a only reported) the
        small fixed point in a is run here on floats.
        """
        n = max(values["reaction_N"], 0.0)
        if n == 0.0:
            return np.zeros(2)
        if self.distributed:
            return self._ellipse(n, np.maximum(self._crimp_curvatures(x, p, guess), 0.0))
        # punctual: solve F(a) = a_Hertz(N, κ(a)) − a = 0 by Newton with the exact
        # Jacobian F' = ∂a_Hertz/∂κ · diag(dκ/da) − I (κ clamped at 0 has slope 0),
        # from the caller's guess (the previous increments' extrapolation) or,
        # without one, from the ellipse without crimp curvature; a step that does
        # not shrink |F| is replaced by the damped fixed-point step a + F/2
        curvature = self._punctual_curvature_slopes(x, p)

        def residual(a):
            """(F(a), F'(a)), or None where a trial a has no Hertz ellipse."""
            if not (a[0] > 0.0 and a[1] > 0.0):
                return None
            kappa, slope = curvature(a)
            try:
                h, dh_dkappa = self._ellipse_jacobian(n, np.maximum(kappa, 0.0))
            except SweepError:
                return None
            return h - a, dh_dkappa * np.where(kappa > 0.0, slope, 0.0) - np.eye(2)

        def newton_step(r, jac):
            """−F'⁻¹F of the 2 × 2 system (Cramer's rule), or None if F' is singular."""
            (j00, j01), (j10, j11) = jac.tolist()
            r0, r1 = r.tolist()
            det = j00 * j11 - j01 * j10
            if not (det != 0.0 and math.isfinite(det)):
                return None
            return np.array([(j01 * r1 - j11 * r0) / det, (j10 * r0 - j00 * r1) / det])

        guess = np.asarray(guess, float)
        a = guess.copy() if guess.shape == (2,) and np.all(np.isfinite(guess)) else np.zeros(2)
        f = residual(a)
        if f is None:
            a = self._ellipse(n, np.zeros(2))
            f = residual(a)
        tol = self.settings.patch_tol
        for _ in range(200):
            if f is None:
                break
            r, jac = f
            if abs(r[0]) <= tol * (a[0] + r[0]) and abs(r[1]) <= tol * (a[1] + r[1]):
                return a + r
            step = newton_step(r, jac)
            trial = a if step is None else a + step
            f_trial = residual(trial)
            if f_trial is None or max(abs(f_trial[0][0]), abs(f_trial[0][1])) >= max(abs(r[0]), abs(r[1])):
                trial = a + 0.5 * r
                f_trial = residual(trial)
            a, f = trial, f_trial
        raise SweepError(f"the reported Hertz ellipse did not converge at N = {n:.6g} N")

    def patch_newton_step(self, sol: Solution, p, values, a):
        """Newton step on F(a) = a_Hertz(N(a), κ(a)) − a, derivatives by the KKT.

        dN/da and dθ/da come from the exact parametric sensitivity of the NLP
        (:mod:`woven_nlp.kkt`); ∂a_Hertz/∂N = a/(3N) exactly (a ∝ N^(1/3) at fixed
        curvature) and ∂a_Hertz/∂κ exactly (contact.hertz_jacobian). Returns
        (F, step, (dx/da, dλ_g/da) or None); a converged F (|F| ≤ patch_tol·a)
        needs no derivatives and gets a zero step.
        """
        n = values["reaction_N"]
        ex = sol.extras or {}
        hertz = None
        if "kappa" in ex:  # κ of the solve's own evaluation
            hertz = self._ellipse_jacobian(n, np.asarray(ex["kappa"]).ravel())
            if np.all(np.abs(hertz[0] - a) <= self.settings.patch_tol * a):
                return hertz[0] - a, np.zeros(2), None
        active_x, active_g, _ = self.kkt.active_sets(sol.x, sol.lam_x, sol.lam_g)
        if "dkappa_da" in ex and not active_x.any() and active_g.all():
            # the Newton solve's own implicit derivatives: the same KKT system
            dkappa_da, dn_da = ex["dkappa_da"], ex["dN_da"].ravel()
            dx_da, dlam_da = ex["dx_da"], ex["dlam_da"]
        else:
            kappa, dkappa_da, dn_da, dx_da, dlam_da = (np.asarray(v) for v in self._patch_function()(
                sol.x, p, sol.lam_g, (~active_x).astype(float), active_g.astype(float))[:5])
            dn_da = dn_da.ravel()
            hertz = self._ellipse_jacobian(n, kappa.ravel())
        h, dh_dkappa = hertz
        if not (np.all(np.isfinite(dkappa_da)) and np.all(np.isfinite(dn_da))):
            # singular KKT matrix (no strict active set): the damped fixed-point step
            return h - a, 0.5 * (h - a), None
        jac = np.outer(h / (3.0 * n), dn_da) + dh_dkappa @ dkappa_da - np.eye(2)
        residual = h - a
        try:
            step = -np.linalg.solve(jac, residual)
        except np.linalg.LinAlgError:
            step = 0.5 * residual
        derivs = (dx_da, dlam_da) if np.all(np.isfinite(dx_da)) and np.all(np.isfinite(dlam_da)) else None
        return residual, step, derivs

    # ----------------------------------------------------------------- solves
    def evaluate(self, sol: Solution, p: np.ndarray) -> dict:
        out = np.asarray(self._outputs(sol.x, p, sol.lam_g)).ravel().tolist()
        return dict(zip(self._output_names, out))

    def solve_nlp(self, p, x0, lam_x=None, lam_g=None, derivatives: bool = True) -> Solution:
        """One NLP solve at fixed p: the active-set Newton step when warm, else IPOPT.
        ``derivatives=False``: the Newton solve evaluates κ without the patch derivatives."""
        if self.newton is not None and lam_g is not None:
            sol = self.newton.solve(p, x0, lam_g, derivatives)
            if sol is not None:
                return sol
        sol = self.solver.solve(p, x0, lam_x, lam_g)
        return self.newton.polish(sol, p) if self.newton is not None else sol

    def solve_increment(self, load_warp, load_weft, history):
        """The next state of the path at this load: the joint Newton solve of x, λ and
        the patch (woven_nlp.increment) from the extrapolated path, else
        :meth:`solve_consistent` from the same extrapolation. Returns (sol, state or None)."""
        inc = self.increment
        if inc is not None:
            z0 = inc.predicted(history, load_warp)
            # compressions held at the Kawabata limit: those the last state's bound pushed
            last = inc.held_guess(history[-1].solution)
            state = self._joint_newton(load_warp, load_weft, z0,
                                       increment=self._increment_holding(last))
            if state is None and z0 is not None:
                # failing that: none (a saturated one let go), or those predicted at the
                # limit (a compression saturating)
                second = () if last else inc.near_limit(z0)
                if second != last:
                    state = self._joint_newton(load_warp, load_weft, z0,
                                               increment=self._increment_holding(second))
            if state is not None:
                return state.solution, state
        start_state, start_axes = predicted_start(history, load_warp)
        return self.solve_consistent(load_warp, load_weft, start_axes, start_state)

    def solve_from(self, load_warp, load_weft, stable: State):
        """A solve at this load warm-started from ``stable`` alone (the bisection of the
        branch end, woven_nlp.stability): the nested path, which follows the branch."""
        return self.solve_consistent(load_warp, load_weft, stable.semi_axes, stable)

    def _increment_holding(self, held: tuple[int, ...]) -> IncrementNewton:
        """The joint Newton with these compressions held at their limit (built on first
        use, ~0.15 s: only sweeps whose compressions saturate need one)."""
        if not held:
            return self.increment
        inc = self._held_increments.get(held)
        if inc is None:
            inc = IncrementNewton(self, self.increment.tol, self.increment.patch_tol, held)
            self._held_increments[held] = inc
        return inc

    def _joint_newton(self, load_warp, load_weft, z0, arc_lengths=None, targets=None,
                      increment: IncrementNewton | None = None) -> State | None:
        """The joint Newton solve (woven_nlp.increment) from z0, as a State, or None."""
        if z0 is None:
            return None
        p = self.parameters(load_warp, load_weft, (0.0, 0.0), arc_lengths, targets)
        found = (increment or self.increment).solve(p, z0)
        if found is None:
            return None
        sol, a, values, dlda, z = found
        values = dict(zip(self._output_names, values))
        if folded(values):
            return None
        return State(load_warp, load_weft, a, sol, values, dlda, 1, sol.iterations,
                     sol.seconds, newton_point=z)

    def _solve_rest_iterate(self, a, warm: State | None, arc_lengths, targets):
        """One rest-state solve at the arc lengths S: the joint Newton from the previous
        iterate; for the first, from the initial guess (accepted only where ∇²ₓ𝓛 is
        positive definite, a strict minimum and not a saddle) or else from IPOPT's
        solution at the guessed patch; failing both, :meth:`solve_consistent`."""
        inc = self.increment
        if inc is not None:
            if warm is not None:
                state = self._joint_newton(0.0, 0.0, inc.point(warm), arc_lengths, targets)
            else:
                state = self._rest_newton_from_guess(a, arc_lengths, targets)
            if state is not None:
                return state.solution, state
        return self.solve_consistent(0.0, 0.0, a, warm, arc_lengths, targets)

    def _rest_newton_from_guess(self, a, arc_lengths, targets) -> State | None:
        inc = self.increment
        guess = self.initial_guess()
        z0 = inc.start(guess, [-self._n_guess / FORCE_UNIT_N], a)
        state = self._joint_newton(0.0, 0.0, z0, arc_lengths, targets)
        p = self.parameters(0.0, 0.0, (0.0, 0.0), arc_lengths, targets)
        if state is not None and inc.hessian_is_positive_definite(p, state.newton_point):
            return state
        cold = self.solver.solve(self.parameters(0.0, 0.0, a, arc_lengths, targets), guess)
        if not cold.success:
            return None
        return self._joint_newton(0.0, 0.0, inc.start(cold.x, cold.lam_g, a),
                                  arc_lengths, targets)

    def solve_consistent(self, load_warp, load_weft, a_start, warm: State | None,
                         arc_lengths=None, targets=None):
        """Solve at one load with the patch size made consistent; None on failure."""
        a = np.array(a_start, dtype=float)
        x0 = warm.solution.x if warm else self.initial_guess()
        lam_x = warm.solution.lam_x if warm else None
        lam_g = warm.solution.lam_g if warm else None
        iters, seconds = 0, 0.0
        for it in range(1, self.settings.max_patch_iterations + 1):
            p = self.parameters(load_warp, load_weft, a, arc_lengths, targets)
            # the first solve is followed by a patch step, a re-solve mostly only by its check
            sol = self.solve_nlp(p, x0, lam_x, lam_g, derivatives=it == 1)
            iters += sol.iterations
            seconds += sol.seconds
            if not sol.success:
                return sol, None
            if sol.extras and "values" in sol.extras:  # evaluated with the solve, at this p
                values = dict(zip(self._output_names, sol.extras["values"].ravel().tolist()))
            else:
                values = self.evaluate(sol, p)
            if folded(values):
                sol.success, sol.status = False, "Folded_Yarn"
                return sol, None
            x0, lam_x, lam_g = sol.x, sol.lam_x, sol.lam_g
            if not self.distributed:
                # punctual: the ellipse is only reported; where Hertz has no
                # solution it is reported as NaN and the row says why
                try:
                    a = self.hertz_semi_axes(values, sol.x, p, a)
                except SweepError as exc:
                    log.debug("no Hertz ellipse at P_warp = %.6g N: %s", load_warp, exc)
                    a = np.full(2, np.nan)
                break
            if values["reaction_N"] <= 0.0:
                raise SweepError("the contact opened (N = 0): no Hertz patch to spread the "
                                 "reaction over; use punctual contact for this scene")
            try:
                residual, step, derivs = self.patch_newton_step(sol, p, values, a)
            except SweepError as exc:
                sol.success, sol.status = False, f"No_Hertz_Ellipse ({exc})"
                return sol, None
            if np.all(np.abs(residual) <= self.settings.patch_tol * a):
                break
            # keep the patch positive: never more than halve a in one step
            a_next = np.maximum(a + step, 0.5 * a)
            if derivs is not None:  # first-order predictor of the re-solve: x + (dx/da) Δa
                da = a_next - a
                x0 = sol.x + np.asarray(derivs[0]) @ da
                lam_g = sol.lam_g + np.asarray(derivs[1]) @ da
            a = a_next
        else:
            sol.success, sol.status = False, "Patch_Size_Not_Consistent"
            return sol, None
        if not self.distributed:
            dlda = np.zeros(2)
        elif sol.extras and "dlda" in sol.extras:  # evaluated with the solve, at this p
            dlda = np.asarray(sol.extras["dlda"]).ravel()
        else:
            dlda = np.asarray(self.model.patch_derivative(sol.x, p, sol.lam_g)).ravel()
        state = State(load_warp, load_weft, a, sol, values, dlda, it, iters, seconds)
        return sol, state

    def initial_guess(self) -> np.ndarray:
        sc, m = self.scene, self.model
        x = np.zeros(m.x.numel())
        p = self.parameters(0.0, 0.0, self._a_guess, self.arc_lengths,
                            (sc.weave.weft_spacing_m, sc.weave.warp_spacing_m))
        l0_wa, l0_we = (np.asarray(v).ravel() for v in m.reference_lengths(p))
        x[m.slices["angle_warp"]] = sinusoid_angles(l0_wa, sc.weave.weft_spacing_m,
                                                    sc.warp.diameter_m)
        x[m.slices["angle_weft"]] = sinusoid_angles(l0_we, sc.weave.warp_spacing_m,
                                                    sc.weft.diameter_m)
        if "compression" in m.slices:
            n = self._n_guess
            x[m.slices["compression"]] = m.compression_unknown([
                compression_from_force(n, sc.warp.kawabata_C_m, sc.warp.kawabata_K_m_per_N,
                                       sc.weft.diameter_m) / sc.warp.kawabata_C_m,
                compression_from_force(n, sc.weft.kawabata_C_m, sc.weft.kawabata_K_m_per_N,
                                       sc.warp.diameter_m) / sc.weft.kawabata_C_m,
            ])
        return x

    # ----------------------------------------------------------------- rest
    def solve_rest(self) -> State:
        """The load-free equilibrium with the scene's spacings (MODEL.md §2)."""
        sc = self.scene
        targets = np.array([sc.weave.weft_spacing_m, sc.weave.warp_spacing_m])
        rises = np.array([sc.warp.diameter_m, sc.weft.diameter_m])
        s = np.array([sinusoid_arc_length(targets[0], rises[0]),
                      sinusoid_arc_length(targets[1], rises[1])])
        # Beam estimate of the interlacing force: a half-wave with level ends
        # rises h = (N/2) s³ / (12 B) under the crossing shear N/2.
        compliance = targets**3 / (24.0 * np.array([sc.warp.bending_stiffness_Nm2,
                                                    sc.weft.bending_stiffness_Nm2]))
        self._n_guess = float(rises.sum() / compliance.sum())
        kappa = 0.5 * rises * (math.pi / targets) ** 2
        try:
            a = np.array(crossed_yarn_ellipse(
                self._n_guess, sc.warp.diameter_m, kappa[0], sc.weft.diameter_m, kappa[1],
                sc.warp.transverse_modulus_Pa, sc.warp.poisson_ratio,
                sc.weft.transverse_modulus_Pa, sc.weft.poisson_ratio))
        except ValueError:
            # the sinusoid's crimp curvature exceeds what Hertz allows (tight weaves):
            # start from the ellipse of straight yarns; the patch iteration decides
            a = np.array(crossed_yarn_ellipse(
                self._n_guess, sc.warp.diameter_m, 0.0, sc.weft.diameter_m, 0.0,
                sc.warp.transverse_modulus_Pa, sc.warp.poisson_ratio,
                sc.weft.transverse_modulus_Pa, sc.weft.poisson_ratio))
        self._a_guess = a
        self.arc_lengths = s
        slope = np.ones(2)
        warm, prev = None, None
        for it in range(1, self.settings.max_rest_iterations + 1):
            self._check_patch_fits(a, s)
            sol, state = self._solve_rest_iterate(a, warm, s, targets)
            if state is None:
                raise SweepError(f"rest state: IPOPT failed ({sol.status}) at iteration {it}")
            x = np.array([state.values["projected_warp_m"], state.values["projected_weft_m"]])
            resid = targets - x
            if np.all(np.abs(resid) <= self.settings.rest_tol * targets):
                break
            if prev is not None:
                ds, dx = s - prev[0], x - prev[1]
                ok = np.abs(ds) > 0
                slope[ok] = np.where(np.abs(dx[ok] / ds[ok]) > 0.1, dx[ok] / ds[ok], slope[ok])
            prev = (s.copy(), x)
            s = s + resid / slope
            a, warm = state.semi_axes, state
        else:
            raise SweepError("rest state: the spacings were not reached "
                             f"(residual {resid} m after {self.settings.max_rest_iterations} iterations)")
        self.arc_lengths = s
        self.rest_projection = x
        # Re-evaluate with the final rest projection so that Δu = 0 at rest.
        p = self.parameters(0.0, 0.0, state.semi_axes)
        state.values = self.evaluate(state.solution, p)
        return state

    # ----------------------------------------------------------------- results
    kind = "unit-cell"
    reason = ""

    def row_values(self, state: State) -> dict:
        """The per-scene physics columns (results.unit_cell_row)."""
        return unit_cell_row(self.scene, state, self.rest_projection)

    def work_increment(self, prev: State, state: State) -> tuple[float, float]:
        """Trapezoid increments of W_ext and W_patch for the whole scene (cells copies)."""
        sc = self.scene
        cells = sc.weave.warp_count * sc.weave.weft_count
        v, pv = state.values, prev.values
        w_ext = cells * (0.5 * (state.load_warp + prev.load_warp) * (v["du_warp_m"] - pv["du_warp_m"])
                         + 0.5 * (state.load_weft + prev.load_weft) * (v["du_weft_m"] - pv["du_weft_m"]))
        w_patch = cells * float(np.dot(0.5 * (state.dlda + prev.dlda),
                                       state.semi_axes - prev.semi_axes))
        return w_ext, w_patch

    def _check_patch_fits(self, a, s):
        if self.distributed:
            nr = self.scene.contact.points
            for name, ai, si in (("warp", a[0], s[0]), ("weft", a[1], s[1])):
                if 2.0 * (nr - 1) * ai / nr >= 0.9 * si:
                    raise SweepError(
                        f"the Hertz patch along the {name} ({2 * ai:.3g} m) does not fit "
                        f"in its half-wave ({si:.3g} m)")


def build_problem(scene: Scene, tol: float = DEFAULT_TOL, compression_variable: str = "ratio",
                  newton: bool = True, settings: Settings | None = None, **solver_options):
    """Model and solver of ``scene`` in its domain (domains.choose_domain), built once
    (no rest state yet): a :class:`Problem` for the unit cell, a
    :class:`woven_nlp.patch_problem.PatchProblem` for a patch.

    ``settings``: the solvers' tolerances and iteration limits
    (:class:`woven_nlp.state.Settings`; default: its defaults with KKT tolerance ``tol``).

    ``compression_variable`` chooses the unit cell's compression unknown
    (:func:`woven_nlp.energy.build_unit_cell`); ``newton`` enables the unit
    cell's active-set Newton fast path (:mod:`woven_nlp.newton`, IPOPT the
    fallback; False: every solve by IPOPT); ``solver_options`` go to
    :class:`woven_nlp.nlp.Solver` (graph, jit, warm_start, IPOPT options).
    """
    from .domains import choose_domain

    settings = settings or Settings(tol=tol)
    tol = settings.tol
    kind, reason = choose_domain(scene)
    if kind != "unit-cell" and not is_plain(scene.weave.pattern):  # no cell to start from
        return WeavePatchProblem(scene, kind, settings=settings, reason=reason, newton=newton,
                                 repeat=one_repeat(scene), **solver_options)
    if kind != "unit-cell":
        # the patch starts from the unit cell of the same scene under uniform load
        uniform = dataclasses.replace(
            scene, load=dataclasses.replace(scene.load, warp_factors=None, weft_factors=None),
            domain=Domain("unit-cell"))
        cell = build_problem(uniform, settings=settings, **solver_options)
        return PatchProblem(scene, kind, cell, settings=settings, reason=reason,
                            newton=newton, **solver_options)
    t0 = time.perf_counter()
    model = build_unit_cell(scene, compression_variable)
    solver = Solver(model, tol=tol, **solver_options)
    problem = Problem(scene, model, solver, settings=settings)
    if newton:
        problem.newton = ActiveSetNewton(
            model, tol, outputs=problem._outputs,
            derivatives=problem._patch_function() if problem.distributed else None,
            light=problem._curvature_function() if problem.distributed else None)
        problem.increment = IncrementNewton(problem, settings.tol, settings.patch_tol)
    problem.build_seconds = time.perf_counter() - t0
    problem.reason = reason
    return problem


def _progress(k, steps, load, stream):
    if stream is not None:
        stream.write(f"\r  increment {k}/{steps}  P_warp = {load:.4g} N ")
        stream.flush()


def sweep(scene: Scene, *, tol: float = DEFAULT_TOL, progress: bool | None = None,
          problem: Problem | None = None, loads=None,
          settings: Settings | None = None) -> SweepResult:
    """Solve the scene's load path; every reported row is a converged equilibrium.

    ``loads`` (optional) replaces the path k·ΔP by explicit warp loads
    (the first must be 0). ``progress``: a progress line on stderr (default:
    when stderr is a terminal and the sweep is long). ``settings``: the solvers'
    tolerances (:class:`woven_nlp.state.Settings`) of the problem built here.
    """
    loads = sweep_loads(scene, loads, tol)  # checked before any build (woven_nlp.limits)
    problem = problem or build_problem(scene, tol=tol, settings=settings)
    t_start = time.perf_counter()  # the sweep's own time; the build is problem.build_seconds
    sc = scene
    alpha = sc.load.biaxial_ratio
    # progress line: asked for, or by default on a terminal once the sweep has run 1 s
    stream = sys.stderr if (progress or (progress is None and sys.stderr.isatty())) else None
    show_after = 0.0 if progress else 1.0

    rest = problem.solve_rest()
    result = SweepResult(scene=sc, arc_lengths_m=problem.arc_lengths.copy(),
                         rest_projection_m=problem.rest_projection.copy(),
                         build_seconds=problem.build_seconds, domain=problem.kind)
    result.add(rest, works=(0.0, 0.0), physics=problem.row_values(rest))
    history = [rest]
    w_ext, w_patch = 0.0, 0.0

    def accept(state: State):
        nonlocal w_ext, w_patch
        d_ext, d_patch = problem.work_increment(history[-1], state)
        w_ext += d_ext
        w_patch += d_patch
        history.append(state)

    try:  # SIGINT / SIGTERM: keep the converged rows, marked (results.SweepResult.interrupt)
        for k, target in enumerate(loads[1:], start=1):
            if time.perf_counter() - t_start >= show_after:
                _progress(k, len(loads) - 1, target, stream)
            start = history[-1].load_warp
            step = target - start
            cuts, load = 0, start
            failure = None
            iters = patch_iters = 0
            seconds = 0.0
            while load != target:
                trial = target if abs(step) >= abs(target - load) else load + step
                sol, state = problem.solve_increment(trial, alpha * trial, history)
                iters += sol.iterations
                seconds += sol.seconds
                if state is not None and stability.compressed(trial, alpha * trial):
                    # compression: a state that is unstable or has lost contact ends the branch
                    why = stability.inadmissibility(problem, state)
                    if why:
                        state, sol.status = None, why
                if state is None:
                    if cuts >= problem.settings.max_cuts:
                        failure = (trial, sol.status)
                        break
                    cuts += 1
                    step *= 0.5
                    log.info("increment %d: %s at P = %.6g N, halving the step", k,
                             sol.status, trial)
                    continue
                patch_iters += state.patch_iterations
                accept(state)
                load = trial
            if failure is not None and stability.compressed(failure[0], alpha * failure[0]):
                end = stability.locate_branch_end(problem, history[-1], failure[0], alpha)
                if end is not None:
                    result.stop(end.message, end.critical_load_N)
                    break
            if failure is not None:
                result.stop(f"no converged equilibrium ({failure[1]}) at P_warp = {failure[0]:.6g} N "
                            f"after {problem.settings.max_cuts} step halvings; rows up to "
                            f"P_warp = {result.rows[-1]['load_warp_N']:.6g} N kept", failure[0])
                break
            state = history[-1]
            state.iterations, state.patch_iterations, state.seconds = iters, patch_iters, seconds
            result.add(state, works=(w_ext, w_patch), physics=problem.row_values(state))
    except KeyboardInterrupt as exc:
        result.interrupt(exc, target)
    if stream is not None and time.perf_counter() - t_start >= show_after:
        stream.write("\n")
    result.wall_seconds = time.perf_counter() - t_start
    return result
