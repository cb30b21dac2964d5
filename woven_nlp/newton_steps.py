"""The joint Newton iteration of one load increment, written once for every domain.

A domain supplies its step and its check (woven_nlp.increment for the unit cell,
woven_nlp.patch_newton for a patch); from z₀, until the residual passes

    z ← z + dz,   dz = −J(z)⁻¹ R(z),     ‖R_KKT(z)‖_∞ ≤ tol  and  ‖R_Hertz(z)‖_∞ ≤ patch_tol,

with R_KKT = (∇ₓ𝓛, g) in the NLP's scaling and R_Hertz the relative Hertz rows, at
most ``max_steps`` steps. Where no KKT row depends on the semi-axes s (punctual contact:
the Hertz rows follow from the equilibrium), a point whose KKT rows pass and whose
Hertz rows do not takes the Newton step of the Hertz rows in s alone,

    s ← s − (∂R_Hertz/∂s)⁻¹ R_Hertz,

2 × 2 blocks, one per crossing: the same root, without a factorisation of the whole
Jacobian (a domain supplies it as ``hertz_step``). Any step or residual that is not
finite (a NaN in the factorised matrix, no Hertz ellipse at z) ends the iteration
without a root: the caller's fallback (the nested IPOPT path) solves the increment.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

#: Newton steps before the increment goes to the fallback.
MAX_STEPS = 12


def bound(function: ca.Function, inputs: list[np.ndarray]):
    """``function`` evaluated on fixed arrays: (buffer, evaluate(), [output arrays]).

    The arrays are read and written in place (CasADi ``Function.buffer``: no conversion
    of the arguments and results at each call); the caller keeps ``inputs`` alive and
    fills them before each call."""
    buffer, evaluate = function.buffer()
    for i, arr in enumerate(inputs):
        buffer.set_arg(i, memoryview(arr))
    outputs = [np.zeros(function.nnz_out(i)) for i in range(function.n_out())]
    for i, arr in enumerate(outputs):
        buffer.set_res(i, memoryview(arr))
    return buffer, evaluate, outputs


def newton_iterations(step, check, z: np.ndarray, tol: float, patch_tol: float,
                      max_steps: int = MAX_STEPS, hertz_step=None) -> int | None:
    """Iterate on ``z`` in place (module docstring): the number of steps taken, or None.

    ``step()`` returns dz at the current z (or raises RuntimeError where its matrix
    cannot be factorised); ``check()`` returns (‖R_KKT‖_∞, ‖R_Hertz‖_∞, ‖R‖₁) at the
    current z, the 1-norm being NaN if any entry is; ``hertz_step()``, if given, the
    step of the Hertz rows in the semi-axes alone (dz, zero but there), taken while the
    KKT rows pass. At least one step is taken: a predicted start rarely passes already,
    and a step from a root stays a root."""
    kkt_passed = False
    for steps in range(1, max_steps + 1):
        try:
            dz = hertz_step() if kkt_passed else step()
        except RuntimeError:
            return None
        if not np.isfinite(dz.sum()):
            return None
        z += dz
        norms = check()
        if not np.isfinite(norms[2]):
            return None
        if norms[0] <= tol and norms[1] <= patch_tol:
            return steps
        kkt_passed = hertz_step is not None and norms[0] <= tol
    return None
