r"""Error bars and identifiability of a least-squares fit in log-scaled parameters.

With r_i = (model_i − data_i)/σ_c the residuals weighted by the noise level of
their curve and J = ∂r/∂(ln p) at the fit (exact, from the sensitivities),
the covariance of ln p is

    Cov(ln p) = (JᵀJ)⁻¹ = V diag(1/s_k²) Vᵀ,        J = U diag(s_k) Vᵀ,

(σ_c given, or estimated from the residuals so that Σ r_i² = n − n_params;
then JᵀJ already carries the estimated σ²). Standard error of p_j (delta
method) p_j·√Cov_jj; 95 % interval exp(ln p_j ± q·√Cov_jj), q the normal
quantile 1.96 when every σ is given, Student's t with n − n_params degrees
of freedom when one is estimated. The correlation matrix is Cov_jk/√(Cov_jj Cov_kk).

Identifiability. A right singular vector v_k of the weighted Jacobian is a
combination Σ_j v_jk ln p_j that the data determine with standard error 1/s_k.
It is *not determined* when

* s_k ≤ RANK_RTOL·s_1: numerically zero (the sensitivities agree with
  central differences of whole sweeps to ~5e-7 of their size,
  docs/guides/sensitivities.md; a singular value below 1e-6 of the largest is within that
  accuracy of zero), or
* 1/s_k > LOG_SE_MAX: the data, at their noise, fix the combination no better
  than a factor e^LOG_SE_MAX at one standard error.

A parameter whose standard error in ln p exceeds LOG_SE_MAX, or which loads a
numerically zero direction by more than NULL_LOADING, is unidentifiable: its
standard error and interval are reported as inf (interval (0, inf)), never as a
number.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

#: s_k/s_1 at or below this: the direction is numerically in the null space.
RANK_RTOL = 1e-6
#: Standard error in ln p above this (a factor e): not determined by the data.
LOG_SE_MAX = 1.0
#: |v_jk| above this on a numerically null direction makes p_j unidentifiable.
NULL_LOADING = 1e-3


@dataclass
class Statistics:
    """Error bars of ln p and the singular value decomposition of the weighted Jacobian."""

    std_error_log: np.ndarray      # (n_params,) inf where unidentifiable
    covariance_log: np.ndarray     # (n_params, n_params) over the determined directions
    correlation: np.ndarray
    singular_values: np.ndarray    # descending
    directions: np.ndarray         # (n_params, n_params) columns = right singular vectors
    undetermined: np.ndarray       # (n_params,) bool per singular value
    identifiable: np.ndarray       # (n_params,) bool per parameter
    quantile: float
    quantile_kind: str


def statistics(jac_log: np.ndarray, noise_estimated: bool, dof: int) -> Statistics:
    """:class:`Statistics` of the weighted Jacobian ``jac_log`` = ∂r/∂ln p (module docstring)."""
    from scipy import stats

    n_par = jac_log.shape[1]
    _, s, vt = np.linalg.svd(jac_log, full_matrices=False)
    v = vt.T
    s1 = s[0] if s.size and s[0] > 0 else 0.0
    null = s <= RANK_RTOL * s1
    with np.errstate(divide="ignore"):
        inv_s = np.where(null, 0.0, 1.0 / np.where(s > 0, s, 1.0))
    undetermined = null | (inv_s > LOG_SE_MAX)
    cov = (v * inv_s**2) @ v.T
    se = np.sqrt(np.diag(cov))
    loads_null = np.any(np.abs(v[:, null]) > NULL_LOADING, axis=1) if np.any(null) \
        else np.zeros(n_par, bool)
    identifiable = ~loads_null & (se <= LOG_SE_MAX)
    se = np.where(identifiable, se, math.inf)
    with np.errstate(divide="ignore", invalid="ignore"):
        d = np.sqrt(np.diag(cov))
        corr = cov / np.outer(d, d)
    corr[~np.isfinite(corr)] = math.nan
    corr[~identifiable, :] = math.nan
    corr[:, ~identifiable] = math.nan
    if noise_estimated:
        q, kind = float(stats.t.ppf(0.975, max(dof, 1))), f"Student t, {dof} degrees of freedom"
    else:
        q, kind = float(stats.norm.ppf(0.975)), "normal (noise given)"
    return Statistics(std_error_log=se, covariance_log=cov, correlation=corr,
                      singular_values=s, directions=v, undetermined=undetermined,
                      identifiable=identifiable, quantile=q, quantile_kind=kind)


def _cell(x) -> str:
    """A CSV cell: a plain decimal number (inf for an unbounded error bar)."""
    return repr(float(x))


@dataclass
class FitResult:
    """The fitted parameters, their error bars, and the data against the model.

    ``values``/``start`` in the parameters' SI units; ``std_error`` (delta
    method, p·se(ln p)) and ``ci95`` (exp(ln p ± q·se)) inf where not identifiable.
    ``curves``: per measured column, a dict with ``source``, ``column``,
    ``load_column``, ``load``, ``data``, ``model``, ``sigma``, ``sigma_estimated``.
    ``converged`` False: ``values`` is the best point reached (``message`` says why).
    """

    scene: object
    start_scene: object
    params: list[str]
    start: np.ndarray
    values: np.ndarray
    stats: Statistics
    curves: list[dict]
    converged: bool
    message: str
    iterations: int = 0
    evaluations: int = 0
    jacobians: int = 0
    sweeps: int = 0
    wall_seconds: float = 0.0
    notes: list[str] = field(default_factory=list)

    @property
    def std_error(self) -> np.ndarray:
        return self.values * self.stats.std_error_log

    @property
    def ci95(self) -> tuple[np.ndarray, np.ndarray]:
        half = self.stats.quantile * self.stats.std_error_log
        return self.values * np.exp(-half), self.values * np.exp(half)

    @property
    def identifiable(self) -> np.ndarray:
        return self.stats.identifiable

    def combinations(self) -> list[str]:
        """The undetermined combinations of ln p, one line each (empty if none)."""
        out = []
        st = self.stats
        for k in np.flatnonzero(st.undetermined):
            v = st.directions[:, k]
            v = v * np.sign(v[np.argmax(np.abs(v))])
            terms = " ".join(f"{c:+.3f}·ln({p})" for c, p in zip(v, self.params)
                             if abs(c) > NULL_LOADING)
            se = 1.0 / st.singular_values[k] if st.singular_values[k] > 0 else math.inf
            out.append(f"{terms}: singular value {st.singular_values[k]:.3g} "
                       f"(standard error {se:.3g} in ln)")
        return out

    def to_csv(self, path: str | Path) -> None:
        """parameter, start, value, std_error, ci95_low, ci95_high, identifiable."""
        low, high = self.ci95
        with open(path, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(["parameter", "start", "value", "std_error", "ci95_low", "ci95_high",
                        "identifiable"])
            for j, key in enumerate(self.params):
                ok = bool(self.identifiable[j])
                w.writerow([key, _cell(self.start[j]), _cell(self.values[j]),
                            _cell(self.std_error[j]), _cell(low[j] if ok else 0.0),
                            _cell(high[j]), "true" if ok else "false"])

    def correlation_to_csv(self, path: str | Path) -> None:
        """The correlation matrix of ln p (nan for an unidentifiable parameter)."""
        with open(path, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(["parameter", *self.params])
            for j, key in enumerate(self.params):
                w.writerow([key, *(_cell(c) for c in self.stats.correlation[j])])

    def singular_values_to_csv(self, path: str | Path) -> None:
        """Singular values of the weighted Jacobian in ln p, descending, with their
        right singular vectors (one column per parameter) and whether they are determined."""
        st = self.stats
        with open(path, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(["singular_value", "relative", "determined",
                        *(f"v_{p}" for p in self.params)])
            s1 = st.singular_values[0] if st.singular_values[0] > 0 else 1.0
            for k, s in enumerate(st.singular_values):
                w.writerow([_cell(s), _cell(s / s1), "false" if st.undetermined[k] else "true",
                            *(_cell(c) for c in st.directions[:, k])])

    def table(self) -> str:
        low, high = self.ci95
        lines = [f"{'parameter':32s} {'start':>11} {'value':>13} {'std error':>11} "
                 f"{'95 % interval':>25}"]
        for j, key in enumerate(self.params):
            if self.identifiable[j]:
                ci = f"[{low[j]:.5g}, {high[j]:.5g}]"
                se = f"{self.std_error[j]:11.3g}"
            else:
                ci, se = "not identifiable", f"{'inf':>11}"
            lines.append(f"{key:32s} {self.start[j]:11.4g} {self.values[j]:13.7g} {se} {ci:>25}")
        return "\n".join(lines)

    def summary(self) -> str:
        state = "converged" if self.converged else "STOPPED without convergence (best point)"
        chi2 = sum(float(np.sum(((c["model"] - c["data"]) / c["sigma"]) ** 2))
                   for c in self.curves)
        n = sum(len(c["data"]) for c in self.curves)
        return (f"fit of {len(self.params)} parameters to {n} points: {state}; "
                f"{self.iterations} iterations, {self.evaluations} model evaluations "
                f"({self.sweeps} sweeps, {self.jacobians} Jacobians), weighted residual sum {chi2:.4g}; "
                f"intervals {self.stats.quantile_kind}; wall {self.wall_seconds:.2f} s")
