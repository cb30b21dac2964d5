r"""LAW158's parameters fitted to the biaxial map by least squares.

The unknowns θ are the logarithms of S1, S2, FLEX, FLEX1, FLEX2 and of the slopes
of the fibre functions f1, f2 on the segments of fixed abscissae
:func:`knots` (f(0) = 0): every parameter stays positive and every segment's
slope strictly positive, as OpenRadioss requires. The residuals are the
differences of the fibre stresses of :class:`woven_nlp.export.law158.Law158`
(its balance solved at the map's strains) and the map's stresses, over the
reached grid points and both uniaxial edges (both stresses at each, so that an
unloaded family's stress is fitted to zero), divided by the largest stress of
the map:

    min_θ Σ_points Σ_families ((σ_law(ε; θ) − σ_map) / σ_max)².

SciPy's trust-region least squares (``least_squares``, method "trf") with its
two-point difference Jacobian in θ: the law is a cheap NumPy evaluation of 13
parameters, and differences of it are accurate to far below the misfit. The
misfit is reported per curve of the map (each table curve at a fixed
transverse strain and each uniaxial edge): the largest |σ_law − σ_map| on it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from .biaxial import BiaxialMap, reached
from .law158 import Law158

#: fibre-elongation abscissae of the fibre functions, as multiples of strain_max
KNOT_FRACTIONS = (-2.0, 0.0, 1.0 / 3.0, 2.0 / 3.0, 1.0, 1.5)


def knots(strain_max: float) -> np.ndarray:
    return strain_max * np.array(KNOT_FRACTIONS)


@dataclass
class Calibration:
    law: Law158
    misfit: list[tuple[str, float, float]]  # (curve, max |Δσ| [Pa], that / the curve's max |σ|)
    stress_scale_Pa: float
    evaluations: int
    rms: float


def _function(x: np.ndarray, log_slopes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    y = np.concatenate([[0.0], np.cumsum(np.exp(log_slopes) * np.diff(x))])
    zero = int(np.flatnonzero(x == 0.0)[0])
    return x, y - y[zero]


def law_from(theta: np.ndarray, x: np.ndarray) -> Law158:
    n = len(x) - 1
    s1, s2, flex, flex1, flex2 = np.exp(theta[:5])
    return Law158(float(s1), float(s2), float(flex), float(flex1), float(flex2),
                  _function(x, theta[5:5 + n]), _function(x, theta[5 + n:5 + 2 * n]))


def points(fabric: BiaxialMap) -> dict[str, np.ndarray]:
    """The map's reached points: strains, stresses and the curves each belongs to."""
    rows = [r for r in fabric.rows if reached(r)]
    out = {k: np.array([r[k] for r in rows]) for k in
           ("strain_warp", "strain_weft", "stress_warp_Pa", "stress_weft_Pa")}
    out["rows"] = rows
    return out


def curves(fabric: BiaxialMap, pts: dict) -> list[tuple[str, np.ndarray, str]]:
    """(name, indices into the points, the stress column) of every curve of the map."""
    rows, out = pts["rows"], []
    for k, value in enumerate(fabric.strains):
        warp = [n for n, r in enumerate(rows) if r["point"] == "grid" and r["j"] == k]
        weft = [n for n, r in enumerate(rows) if r["point"] == "grid" and r["i"] == k]
        out.append((f"warp stress at weft strain {value:g}", np.array(warp), "stress_warp_Pa"))
        out.append((f"weft stress at warp strain {value:g}", np.array(weft), "stress_weft_Pa"))
    for fam in ("warp", "weft"):
        edge = [n for n, r in enumerate(rows) if r["point"] == f"uniaxial_{fam}"]
        out.append((f"uniaxial {fam}: {fam} stress", np.array(edge), f"stress_{fam}_Pa"))
    return out


def misfit(law: Law158, fabric: BiaxialMap) -> list[tuple[str, float, float]]:
    """Per curve of the map: (name, max |σ_law − σ_map| [Pa], relative to the curve's max)."""
    pts = points(fabric)
    sc, st, _ = law.solve(pts["strain_warp"], pts["strain_weft"])
    model = {"stress_warp_Pa": sc, "stress_weft_Pa": st}
    out = []
    for name, idx, col in curves(fabric, pts):
        if len(idx) == 0:
            continue
        err = float(np.max(np.abs(model[col][idx] - pts[col][idx])))
        top = float(np.max(np.abs(pts[col][idx])))
        out.append((name, err, err / top if top > 0 else math.inf))
    return out


def calibrate(fabric: BiaxialMap) -> Calibration:
    """LAW158 fitted to ``fabric`` (module docstring), started from the fabric's rest
    crimps (S1, S2) and a fibre modulus of the map's largest stress over strain."""
    pts = points(fabric)
    rest_crimp = [c if math.isfinite(c) else 0.05 for c in fabric.rest_crimp]
    x = knots(fabric.strain_max)
    sigma = np.concatenate([pts["stress_warp_Pa"], pts["stress_weft_Pa"]])
    scale = float(np.max(np.abs(sigma)))
    modulus = scale / fabric.strain_max
    n = len(x) - 1
    theta0 = np.concatenate([np.log(np.maximum(rest_crimp, 1e-3)),
                             np.log([0.01 * modulus, 0.1 * modulus, 0.1 * modulus]),
                             np.full(2 * n, math.log(modulus))])
    # every parameter within decades of its scale: the coupling FLEX, unbounded, grows
    # without end where the balance turns into a constraint
    lower = np.concatenate([np.log([1e-3, 1e-3]), np.full(3 + 2 * n, math.log(1e-6 * modulus))])
    upper = np.concatenate([np.log([1.0, 1.0]), np.full(3, math.log(1e2 * modulus)),
                            np.full(2 * n, math.log(1e3 * modulus))])
    last_y = [None]

    def residuals(theta):
        law = law_from(theta, x)
        try:
            sc, st, y = law.solve(pts["strain_warp"], pts["strain_weft"], last_y[0])
        except (ArithmeticError, FloatingPointError):
            return np.full(sigma.size, 1e3)
        last_y[0] = y
        return (np.concatenate([sc, st]) - sigma) / scale

    with np.errstate(all="ignore"):
        fit = least_squares(residuals, np.clip(theta0, lower, upper), bounds=(lower, upper),
                            method="trf", max_nfev=200 * len(theta0))
    law = law_from(fit.x, x)
    return Calibration(law, misfit(law, fabric), scale, int(fit.nfev),
                       float(np.sqrt(np.mean(fit.fun ** 2))))
