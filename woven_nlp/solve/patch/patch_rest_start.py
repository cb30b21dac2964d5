"""The warm start of a plain patch's rest state: the unit cell's rest state tiled over
every yarn of the patch (woven_nlp.solve.patch.patch_problem: the periodic patch at P = 0 is the
unit cell repeated; the finite patch's yarns end at half-wave midpoints)."""

from __future__ import annotations

import casadi as ca
import numpy as np

from woven_nlp.numerics.nlp import Solution
from woven_nlp.numerics.state import State


def tiled_start(problem, cell_state, semi_axes, targets) -> State:
    """Warm start of the rest state: the unit cell's rest half-wave repeated over every
    yarn, its contact and bound multipliers at every crossing, and the chain conditions'
    multipliers by least squares on the Lagrangian's stationarity."""
    m = problem.model
    cell = problem.cell.model
    x = tiled_primal(m, cell, cell_state)
    lam_x = np.zeros(x.size)
    lam_g = np.zeros(m.lbg.size)
    lam_g[m.g_slices["gap"]] = cell_state.solution.lam_g[0]
    if "compression" in cell.slices:
        cx = cell_state.solution.lam_x[cell.slices["compression"]]
        lam_x[m.slices["compression_warp"]] = cx[0]
        lam_x[m.slices["compression_weft"]] = cx[1]
    p = problem.parameters(0.0, 0.0, semi_axes, problem.arc_lengths, targets)
    grad = np.asarray(problem.solver.warm.get_function("nlp_grad_f")(x, p)[1]).ravel()
    jac = problem.solver.warm.get_function("nlp_jac_g")(x, p)[1]
    rest = np.flatnonzero(m.lbg == m.ubg)
    j_r = jac[list(rest), :]
    residual = grad + np.asarray(ca.mtimes(jac.T, ca.DM(lam_g))).ravel() + lam_x
    normal = ca.mtimes(j_r, j_r.T)
    lam_g[rest] = -np.asarray(ca.solve(normal, ca.mtimes(j_r, ca.DM(residual)),
                                       "csparse")).ravel()
    sol = Solution(x, lam_x, lam_g, 0.0, True, "tiled", 0, 0.0)
    return State(0.0, 0.0, semi_axes, sol, {}, np.zeros(0), 0, 0, 0.0)


def tiled_primal(m, cell, cell_state) -> np.ndarray:
    """The unit cell's (model ``cell``) rest half-wave repeated over every yarn of the
    patch model ``m``."""
    views = cell.unpack(cell_state.solution.x)
    odd = m.scene.discretization.segments_per_half_wave % 2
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
