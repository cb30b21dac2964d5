"""Starting points of a load increment: secant extrapolation of the converged path.

With the last two converged states at loads P₀ < P₁ and the next load P,
t = (P − P₁)/(P₁ − P₀), the increment starts from

    x = x₁ + t (x₁ − x₀),   λ = λ₁ + t (λ₁ − λ₀)

(primal point and contact multiplier; the bound multipliers are kept from
the last state, their sign being what the warm start needs). The error of
the start is O(ΔP²) instead of the O(ΔP) of the last state, so IPOPT starts
closer to the solution; the result does not depend on the start beyond the
solver's tolerance. Before two states exist, the last state is the start.
"""

from __future__ import annotations

import dataclasses

import numpy as np


def secant_start(history, load):
    """A copy of the last state whose solution is the extrapolated start at ``load``."""
    last = history[-1]
    if len(history) < 2 or history[-2].load_warp == last.load_warp:
        return last
    prev = history[-2]
    t = (load - last.load_warp) / (last.load_warp - prev.load_warp)
    s1, s0 = last.solution, prev.solution
    guess = dataclasses.replace(
        s1, x=s1.x + t * (s1.x - s0.x), lam_g=s1.lam_g + t * (s1.lam_g - s0.lam_g),
        lam_x=np.array(s1.lam_x, copy=True))
    return dataclasses.replace(last, solution=guess)
