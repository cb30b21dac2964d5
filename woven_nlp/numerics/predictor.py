"""Starting points of a load increment: polynomial extrapolation of the converged path.

With the last q converged states (q ≤ 3) at distinct loads P₀, …, P_{q−1} and
the next load P, a quantity y (primal point, contact multiplier, patch
semi-axes) starts from the Lagrange extrapolation

    y(P) = Σᵢ wᵢ yᵢ,   wᵢ = Πⱼ≠ᵢ (P − Pⱼ)/(Pᵢ − Pⱼ),

(the secant x₁ + t (x₁ − x₀) for q = 2; the bound multipliers are kept
from the last state, their sign being what the warm start needs). The error
of the start is O(ΔP^q) instead of the O(ΔP) of the last state, so the
solvers start closer to the solution; the result does not depend on the
start beyond the solver's tolerance. Before two states exist, the last
state is the start.
"""

from __future__ import annotations

import dataclasses

import numpy as np

#: states the extrapolation passes through (3: quadratic)
POINTS = 3


def extrapolation_weights(history, load, points: int = POINTS) -> tuple[list, np.ndarray]:
    """The last ≤ ``points`` states of ``history`` at distinct loads and their Lagrange
    weights at ``load`` (newest first); one state with weight 1 if no two loads differ."""
    chosen = [history[-1]]
    for state in reversed(history[:-1]):
        if len(chosen) == points:
            break
        if all(state.load_warp != c.load_warp for c in chosen):
            chosen.append(state)
    loads = [c.load_warp for c in chosen]
    w = np.ones(len(chosen))
    for i, pi in enumerate(loads):
        for j, pj in enumerate(loads):
            if j != i:
                w[i] *= (load - pj) / (pi - pj)
    return chosen, w


def predicted_start(history, load):
    """The extrapolated start at ``load``: (a copy of the last state whose solution is
    the extrapolated x and λ_g, the extrapolated patch semi-axes), one set of weights.

    Semi-axes that extrapolate to ≤ 0 keep the last state's value."""
    last = history[-1]
    chosen, w = extrapolation_weights(history, load)
    if len(chosen) < 2:
        return last, last.semi_axes
    s1 = last.solution
    guess = dataclasses.replace(
        s1, x=sum(wi * c.solution.x for wi, c in zip(w, chosen)),
        lam_g=sum(wi * c.solution.lam_g for wi, c in zip(w, chosen)),
        lam_x=np.array(s1.lam_x, copy=True))
    axes = sum(wi * c.semi_axes for wi, c in zip(w, chosen))
    return dataclasses.replace(last, solution=guess), np.where(axes > 0, axes, last.semi_axes)


def predicted_point(history, load, point, semi_axes: slice, points: int) -> np.ndarray | None:
    """The joint Newton's start at ``load``: Σᵢ wᵢ zᵢ over the last ≤ ``points`` states
    (z = ``point(state)``, the domain's unknowns; ``semi_axes`` its semi-axes' slice), or
    None if one of those states has no patch (a semi-axis ≤ 0 or NaN). Semi-axes that
    extrapolate to ≤ 0 keep the last state's."""
    chosen, weights = extrapolation_weights(history, load, points)
    if not all(np.all(np.asarray(state.semi_axes) > 0.0) for state in chosen):
        return None  # (False for NaN too)
    z = sum(w * point(state) for w, state in zip(weights, chosen))
    if not np.all(z[semi_axes] > 0.0):
        z[semi_axes] = point(history[-1])[semi_axes]
    return z
