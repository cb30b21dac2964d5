"""What every domain's solver shares, at the bottom of the stack: the converged state,
the sweep's error, the folded-yarn test and the tolerances of the patch and rest
iterations (imported by the unit cell's :mod:`woven_nlp.loadpath` and the patches'
:mod:`woven_nlp.patch_problem` alike, importing neither)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .nlp import Solution

#: Relative tolerance of the patch-size fixed point.
PATCH_TOL = 1e-9
MAX_PATCH_ITERATIONS = 60
#: Relative tolerance of the rest spacings X(S) = spacing.
REST_TOL = 1e-11
MAX_REST_ITERATIONS = 60
MAX_CUTS = 5


def folded(values: dict) -> bool:
    """A state with a non-positive segment length or a vertical segment.

    (ℓ, θ) and (−ℓ, θ + π) describe the same segment: such a state is a folded
    yarn, never a result (any domain's outputs carry min_stretch, max_angle_rad).
    """
    return bool(np.any(values["min_stretch"] <= 0.0)
                or np.any(values["max_angle_rad"] >= 0.5 * math.pi))


class SweepError(RuntimeError):
    """The sweep could not start (e.g. the rest state has no solution)."""


@dataclass
class State:
    """A converged equilibrium: load, patch, solution and its outputs (one cell, SI)."""

    load_warp: float
    load_weft: float
    semi_axes: np.ndarray
    solution: Solution
    values: dict
    dlda: np.ndarray
    patch_iterations: int
    iterations: int
    seconds: float
    #: the state's unknowns in the joint Newton's order (increment.IncrementNewton.point)
    newton_point: np.ndarray | None = None


