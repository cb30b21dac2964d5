"""A crossing's Hertz map, one place for the unit cell and every patch: the ellipse's
semi-axes along the yarns a_Hertz(N, κ_wa, κ_we) of the problem's scene and their exact
Jacobian in the curvatures (woven_nlp.physics.contact: crossed_yarn_ellipse,
hertz_jacobian; docs/model.md §3), at the problem's in-plane shear angle where one is set
(woven_nlp.solve.shear_cell: the half-extents of the sheared ellipse). Where Hertz has no
solution, a SweepError names the force (and the crossing)."""

from __future__ import annotations

import numpy as np

from woven_nlp.numerics.state import SweepError
from woven_nlp.physics.contact import crossed_yarn_ellipse, hertz_jacobian
from woven_nlp.solve import shear_cell


def _arguments(scene, force, kappa) -> list[float]:
    return [force, scene.warp.diameter_m, kappa[0], scene.weft.diameter_m, kappa[1],
            scene.warp.transverse_modulus_Pa, scene.warp.poisson_ratio,
            scene.weft.transverse_modulus_Pa, scene.weft.poisson_ratio]


def crossing_axes(problem, force, kappa, where: str = "") -> np.ndarray:
    """(a_wa, a_we) [m] of a crossing at N = ``force``, κ = ``kappa`` (``where``: the
    crossing, for the message)."""
    if problem.shear_rad:
        return shear_cell.sheared_axes(problem, force, kappa)
    try:
        return np.array(crossed_yarn_ellipse(*_arguments(problem.scene, force, kappa)))
    except ValueError as exc:
        raise SweepError(f"at N = {force:.6g} N{where}: {exc}") from None


def crossing_axes_jacobian(problem, force, kappa, where: str = "") -> tuple[np.ndarray,
                                                                            np.ndarray]:
    """(a_wa, a_we) and ∂(a_wa, a_we)/∂(κ_wa, κ_we) (2 × 2): exact at γ = 0; under shear the
    sheared half-extents' (shear_cell.sheared_axes_jacobian)."""
    if problem.shear_rad:
        return shear_cell.sheared_axes_jacobian(problem, force, kappa)
    try:
        h, jac = hertz_jacobian(np.array(_arguments(problem.scene, force, kappa)))
    except ValueError as exc:
        raise SweepError(f"at N = {force:.6g} N{where}: {exc}") from None
    return h, jac[:, [2, 4]]
