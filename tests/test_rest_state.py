"""The rest state's secant on the arc lengths, and the Hessian inertia test of its start.

References: the scene's spacings (the rest state's projections must meet them to
Settings.rest_tol, read from the model's own outputs) and numpy's dense
eigenvalues of the same Hessian.
"""

import casadi as ca
import numpy as np
import pytest

from woven_nlp.scene import presets
from woven_nlp.loading.loadpath import build_problem, sweep


@pytest.mark.parametrize("name", ["glass-case1", "carbon-case2", "pet"])
@pytest.mark.parametrize("points", [1, 15])
def test_rest_state_meets_the_spacings_in_few_secant_steps(name, points):
    scene = presets.get(name).with_values({"contact.points": points,
                                           "discretization.segments_per_half_wave": 16})
    problem = build_problem(scene)
    solves, iterate = [], problem._solve_rest_iterate

    def counted(*args):
        solves.append(args[2].copy())
        return iterate(*args)

    problem._solve_rest_iterate = counted
    rest = problem.solve_rest()
    w = scene.weave
    projections = np.array([rest.values["projected_warp_m"], rest.values["projected_weft_m"]])
    targets = np.array([w.weft_spacing_m, w.warp_spacing_m])
    assert np.all(np.abs(projections - targets) <= problem.settings.rest_tol * targets)
    # Broyden's 2 × 2 secant converges superlinearly: a diagonal secant took 14-19
    # solves on glass-case1; 10 leaves room for a harder start
    assert len(solves) <= 10, len(solves)
    assert np.array_equal(solves[-1], problem.arc_lengths)


def test_hessian_inertia_agrees_with_dense_eigenvalues():
    """H = ∇²ₓ𝓛 at solved compressed states (positive definite) and at the same
    points under three times the compression (indefinite): the LDLᵀ's verdict is the
    sign of the smallest eigenvalue."""
    scene = presets.get("glass-case1").with_values({
        "contact.points": 1, "load.steps": 6, "load.warp_max_N": -1.5,
        "discretization.segments_per_half_wave": 16})
    problem = build_problem(scene)
    result = sweep(scene, problem=problem, progress=False)
    inc = problem.increment
    (_, evaluate, (values,)), zh, ph, pattern, _ = inc._hessian
    verdicts = set()
    for state in result.states:
        for load in (state.load_warp, 3.0 * state.load_warp - 2.0):
            p = problem.parameters(load, 0.0, (0.0, 0.0))
            z = inc.point(state)
            zh[:], ph[:] = z, p
            evaluate()
            smallest = np.linalg.eigvalsh(np.array(ca.DM(pattern, values))).min()
            verdict = inc.hessian_is_positive_definite(p, z)
            assert verdict == (smallest > 0.0), (load, smallest)
            verdicts.add(verdict)
    assert verdicts == {True, False}
