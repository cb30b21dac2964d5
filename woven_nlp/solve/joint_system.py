r"""The unknowns of an increment's joint Newton system, on every domain.

One load increment is one Newton solve of the equilibrium and the Hertz ellipses
together, on the unit cell (:mod:`woven_nlp.solve.cell.increment`) as on a patch
(:mod:`woven_nlp.solve.patch.patch_newton`), in the same unknowns

    z = (y, λ, s),    y = x with every compression ξ as η = −ln(1 − ξ),    s = a / L,

(x the NLP's unknowns in their own order, λ the constraint multipliers, a the
semi-axes of every crossing's ellipse, L the length unit of the scaled NLP): no
Newton step crosses the Kawabata log limit ξ = 1. This module is what both share:
the map between a state and z (:meth:`JointUnknowns.start`, :meth:`~JointUnknowns.point`),
the load-path predictor (:meth:`~JointUnknowns.predicted`, Lagrange extrapolation of
the last PREDICTOR_POINTS converged z, :func:`woven_nlp.numerics.predictor.predicted_point`),
and the active set (:class:`ActiveSet`: the compressions held at their limit, the
crossings whose contact is open) guessed from the last state. The residual, its
Jacobian and the linear algebra differ by size and stay with each domain: the cell's
small system compiled whole, the patch's per-yarn Functions and nested-dissection LU.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from woven_nlp.numerics.kkt import MULTIPLIER_ACTIVE_TOL
from woven_nlp.numerics.predictor import predicted_point

#: Solution.status of a state solved by a joint Newton system (the active-set Newton's
#: reads "Newton", IPOPT's its own).
STATUS = "joint Newton"
#: States the load-path predictor extrapolates through (cubic: O(ΔP⁴) start error).
PREDICTOR_POINTS = 4
#: Distance 1 − ε − ξ below which a predicted compression is tried as held at its limit.
NEAR_LIMIT = 1e-6


def eta_of(xi, limit):
    """η = −ln(1 − ξ) of compressions ξ, those beyond ``limit`` (1 − ε) taken at it."""
    return -np.log1p(-np.minimum(xi, limit))


def xi_of(eta):
    """ξ = 1 − e^(−η), the compressions of their unknowns η."""
    return -np.expm1(-eta)


@dataclass(frozen=True)
class ActiveSet:
    """The active set of an increment: which compressions are held at their Kawabata
    limit (their bound's multiplier pushes) and which crossings are open (N = 0)."""

    at_limit: np.ndarray  # bool, one per compression unknown (in x's order)
    open: np.ndarray      # bool, one per crossing

    def vector(self) -> np.ndarray:
        """[at_limit; open] as 0/1 floats: the ``held`` input of a patch's system."""
        return np.concatenate([self.at_limit, self.open]).astype(float)


class JointUnknowns:
    """z = (y, λ, s) of a domain with ``nx`` unknowns x, its compressions at the indices
    ``compressions`` of x (each limited to ``limit``, 1 − ε), the semi-axes at the slice
    ``semi_axes`` of z, in units of ``length_unit_m``, and the contact multipliers at the
    slice ``gaps`` of λ (module docstring). ``holds_open``: the domain can hold a crossing
    open (a patch; the unit cell needs its contact closed)."""

    def __init__(self, nx: int, compressions: np.ndarray, limit, semi_axes: slice,
                 length_unit_m: float, gaps: slice, holds_open: bool):
        self.nx = nx
        self.compressions = np.asarray(compressions, dtype=np.int64)
        self.limit = limit
        self.semi_axes = semi_axes
        self.length_unit_m = length_unit_m
        self.gaps = gaps
        self.holds_open = holds_open

    @property
    def unit_m(self) -> float:
        """L, the length unit of the semi-axes in z."""
        unit = self.length_unit_m
        return unit() if callable(unit) else unit

    def start(self, x, lam_g, semi_axes) -> np.ndarray:
        """z of a primal-dual point and its semi-axes (ξ beyond the limit: at it)."""
        y = np.array(x, float).ravel()
        c = self.compressions
        y[c] = eta_of(y[c], self.limit)
        return np.concatenate([y, np.ravel(lam_g),
                               np.asarray(semi_axes, float).ravel() / self.unit_m])

    def point(self, state) -> np.ndarray:
        """z of a converged state (cached on the state; a state of another system, as the
        unit cell's that starts a patch, has another size and is converted afresh)."""
        z = state.newton_point
        if z is None or z.size != self.semi_axes.stop:
            z = state.newton_point = self.start(state.solution.x, state.solution.lam_g,
                                                state.semi_axes)
        return z

    def active_set(self, solution) -> ActiveSet:
        """The guess of the next increment's active set from a solution: the compressions
        whose bound multiplier pushes (above kkt's activity threshold; IPOPT stops some
        1e-8 short of the limit with λ_x (1 − ε − ξ) ≈ μ, the held system then verifies
        the guess at the exact KKT point) and, where the domain holds them, the crossings
        whose contact multiplier is zero."""
        lam_x = np.asarray(solution.lam_x)
        gap = np.asarray(solution.lam_g)[self.gaps]
        opened = gap > -MULTIPLIER_ACTIVE_TOL if self.holds_open else np.zeros(gap.size, bool)
        return ActiveSet(lam_x[self.compressions] > MULTIPLIER_ACTIVE_TOL, opened)

    def near_limit(self, z: np.ndarray) -> np.ndarray:
        """Which compressions of z lie within NEAR_LIMIT of the Kawabata limit."""
        return self.limit + np.expm1(-z[self.compressions]) < NEAR_LIMIT

    def predicted(self, history, load) -> np.ndarray | None:
        """The extrapolated z at ``load``, or None if a state has no ellipse (a ≤ 0 or
        NaN); an open crossing's semi-axes stay as the last state holds them."""
        s = self.semi_axes
        z = predicted_point(history, load, self.point, s, PREDICTOR_POINTS)
        if z is None or not self.holds_open:
            return z
        opened = np.tile(self.active_set(history[-1].solution).open, 2)
        if opened.any():
            z[s][opened] = self.point(history[-1])[s][opened]
        return z


def held_candidates(last: ActiveSet, near: np.ndarray) -> list[ActiveSet]:
    """The active sets a joint solve tries in turn from one start, each once: the last
    state's; its compressions released (a saturated one let go); the compressions the
    start has near the limit (one saturating), with the last state's open crossings; and
    those with every contact closed."""
    none, closed = np.zeros_like(last.at_limit), np.zeros_like(last.open)
    near = np.asarray(near, bool)
    out: list[ActiveSet] = []
    for held in (last, ActiveSet(none, last.open), ActiveSet(near, last.open),
                 ActiveSet(near, closed)):
        if not any(np.array_equal(held.vector(), t.vector()) for t in out):
            out.append(held)
    return out


def first_root(solve, starts, last: ActiveSet, near_limit):
    """The first state a domain's joint system accepts (``solve(z0, held)``: a State or
    None): from each start in turn (None skipped), with each active set of
    :func:`held_candidates` (``near_limit(z0)``: the start's compressions near the
    limit); None if no solve is accepted (the caller's nested path then solves)."""
    for z0 in starts:
        if z0 is None:
            continue
        for held in held_candidates(last, near_limit(z0)):
            state = solve(z0, held)
            if state is not None:
                return state
    return None
