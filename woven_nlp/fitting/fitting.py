r"""Fit scene parameters to measured curves: bounded least squares with exact Jacobians.

Minimise over θ = ln p (p the chosen scene constants)

    ½ Σ_curves Σ_i ((y_model(P_i; p) − y_i) / σ_c)²,     ln p_start − ln F ≤ θ ≤ ln p_start + ln F,

with ``scipy.optimize.least_squares`` (trust region reflective, F =
``bound_factor``). The model is evaluated exactly at the measured loads:

* a tensile curve by one sweep of the scene with ``loads = [0, P_1, …]``
  (:func:`woven_nlp.sweep`), at the curve's biaxial ratio; its Jacobian
  ∂y/∂ln p = p·∂y/∂p from :func:`woven_nlp.sensitivity` on that same sweep
  (exact: implicit function theorem on the KKT conditions, no extra sweep);
* a compression curve by the Kawabata law (Eq. 19, docs/model.md §4)
  d = C(1 − exp(−K·N/L_c)), L_c the diameter of the crossing yarn, with
  ∂d/∂C = 1 − e, ∂d/∂K = C·e·N/L_c, ∂d/∂L_c = −C·e·K·N/L_c², e = exp(−K·N/L_c).

σ_c is the stated noise of the curve's column, or, when none is given,
estimated from the residuals: σ_c² = RSS_c / (n_c − n_params·n_c/n), the
fit repeated with the new weights until they settle (at most
``MAX_REWEIGHTS`` times). Error bars and the identifiability verdict:
:mod:`woven_nlp.fitting.fit_stats`. A trial point where a sweep does not complete
gets a large constant residual, so the solver rejects the step.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from woven_nlp.physics import kawabata
from woven_nlp.fitting.fit_data import Curve, DataError, read_curve
from woven_nlp.fitting.fit_stats import FitResult, statistics
from woven_nlp.loading.loadpath import SweepError, build_problem, sweep
from woven_nlp.numerics.nlp import DEFAULT_TOL
from woven_nlp.scene.schema import Scene, SceneError
from woven_nlp.derivatives.sensitivities import parameter_keys, sensitivity
from woven_nlp.derivatives.sensitivity_result import scene_value

log = logging.getLogger(__name__)

MAX_REWEIGHTS = 4
#: Relative change of every estimated σ below which the reweighting stops.
REWEIGHT_RTOL = 1e-3


class FitError(ValueError):
    """A fit that cannot be set up (bad parameter, data that do not match the scene)."""


class _ModelFailed(Exception):
    """The model has no value or no derivative at a trial point."""


def fit_parameter_keys(scene: Scene) -> list[str]:
    """Scene keys a fit can adjust: the real-valued yarn and weave constants."""
    return [k for k in parameter_keys(scene) if not k.startswith("load.")]


def check_parameters(scene: Scene, params) -> list[str]:
    """The parameter keys, or a :class:`FitError` naming the bad one."""
    params = list(params)
    if not params:
        raise FitError("no fit parameter given (--param KEY)")
    allowed = fit_parameter_keys(scene)
    every = set(allowed) | {f"{t}.{f}" for t, table in scene.to_dict().items()
                            if isinstance(table, dict) for f in table}
    for key in params:
        if key.startswith("load."):
            raise FitError(f"{key!r} is the test's loading, not a fabric property: the loads "
                           "come from the data")
        if key not in every:
            raise FitError(f"{key!r} is not a key of the scene; fit parameters are "
                           f"{', '.join(allowed)}")
        if key not in allowed:
            raise FitError(f"{key!r} is not a real-valued scene constant (no derivative); "
                           f"fit parameters are {', '.join(allowed)}")
    if len(set(params)) != len(params):
        raise FitError("a fit parameter is given twice")
    return params


@dataclass
class _Block:
    """One measured column of one curve: data, noise, where its model values come from."""

    curve: Curve
    column: str
    data: np.ndarray
    load: np.ndarray        # per-yarn warp load (tensile) or contact force (compression)
    sigma: float
    estimated: bool


class _Model:
    """The residual vector and its Jacobian in ln p, one sweep per tensile load path."""

    def __init__(self, scene: Scene, blocks: list[_Block], params: list[str], tol: float):
        self.scene, self.blocks, self.params, self.tol = scene, blocks, params, tol
        self.cache: dict[bytes, dict] = {}
        self.evaluations = self.sweeps = self.jacobians = 0

    def scene_at(self, theta) -> Scene:
        return self.scene.with_values({k: float(math.exp(t)) for k, t in zip(self.params, theta)})

    def _paths(self, scene):
        """Tensile blocks grouped by biaxial ratio: {alpha: sorted positive loads}."""
        paths = {}
        for b in self.blocks:
            if b.curve.kind == "tensile":
                alpha = b.curve.biaxial_ratio
                alpha = scene.load.biaxial_ratio if alpha is None else alpha
                paths.setdefault(alpha, set()).update(float(v) for v in b.load if v > 0.0)
        return {a: [0.0, *sorted(v)] for a, v in paths.items()}

    def _state(self, theta) -> dict:
        key = np.asarray(theta, float).tobytes()
        if key in self.cache:
            return self.cache[key]
        self.evaluations += 1
        scene = self.scene_at(theta)
        runs = {}
        for alpha, loads in self._paths(scene).items():
            sc = scene if alpha == scene.load.biaxial_ratio else \
                scene.with_values({"load.biaxial_ratio": alpha})
            try:
                problem = build_problem(sc, tol=self.tol)
                result = sweep(sc, tol=self.tol, problem=problem, loads=loads, progress=False)
            except SweepError as exc:
                raise _ModelFailed(f"the sweep could not start: {exc}") from None
            finally:
                self.sweeps += 1
            result.raise_if_interrupted()  # a signal stops the fit, not only this trial
            if not result.complete:
                raise _ModelFailed(f"the sweep stopped: {result.stopped}")
            runs[alpha] = (sc, problem, result, {v: i for i, v in enumerate(loads)})
        state = {"scene": scene, "runs": runs}
        state["model"] = [self._values(b, state) for b in self.blocks]
        self.cache = {key: state}
        return state

    def _alpha(self, b, scene):
        return scene.load.biaxial_ratio if b.curve.biaxial_ratio is None else b.curve.biaxial_ratio

    def _values(self, b: _Block, state) -> np.ndarray:
        scene = state["scene"]
        if b.curve.kind == "compression":
            yarn, other = _yarns(b.curve.yarn, scene)
            return np.asarray(kawabata.compression_from_force(
                b.load, yarn.kawabata_C_m, yarn.kawabata_K_m_per_N, other.diameter_m), float)
        _, _, result, index = state["runs"][self._alpha(b, scene)]
        rows = [index[float(v)] for v in b.load]
        column, factor = _model_column(b)
        return factor * result[column][rows]

    def residuals(self, theta) -> np.ndarray:
        state = self._state(theta)
        return np.concatenate([(m - b.data) / b.sigma for m, b in zip(state["model"], self.blocks)])

    def jacobian(self, theta) -> np.ndarray:
        """∂r/∂ln p: sensitivities on the sweeps of the residuals, times p (chain rule)."""
        state = self._state(theta)
        self.jacobians += 1
        log.info("fit: Jacobian %d at %s", self.jacobians,
                 ", ".join(f"{k} = {math.exp(t):.6g}" for k, t in zip(self.params, theta)))
        scene = state["scene"]
        p = np.exp(np.asarray(theta, float))
        sens = {}
        for alpha, (sc, problem, result, _) in state["runs"].items():
            outputs = sorted({_model_column(b)[0] for b in self.blocks
                              if b.curve.kind == "tensile" and self._alpha(b, scene) == alpha})
            sens[alpha] = sensitivity(sc, self.params, outputs, tol=self.tol, result=result,
                                      problem=problem)
        parts = []
        for b in self.blocks:
            if b.curve.kind == "compression":
                d = _kawabata_jacobian(b, scene, self.params)
            else:
                s = sens[self._alpha(b, scene)]
                _, _, _, index = state["runs"][self._alpha(b, scene)]
                rows = [index[float(v)] for v in b.load]
                column, factor = _model_column(b)
                d = factor * np.stack([s.d(column, k)[rows] for k in self.params], axis=1)
                if not np.all(np.isfinite(d)):
                    bad = int(np.flatnonzero(~np.all(np.isfinite(d), axis=1))[0])
                    why = "; ".join(s.reasons[rows[bad]]) or "not finite"
                    raise _ModelFailed(f"no derivative of {column} at load {b.load[bad]:g} N: "
                                       f"{why}")
            parts.append(d * p[None, :] / b.sigma)
        return np.vstack(parts)


def _yarns(which: str, scene: Scene):
    """(the compressed yarn, the crossing yarn whose diameter is the contact length L_c)."""
    return (scene.warp, scene.weft) if which == "warp" else (scene.weft, scene.warp)


def _model_column(b: _Block) -> tuple[str, float]:
    """The sweep column behind a measured column and its factor (elongation = strain·gauge)."""
    if b.column.startswith("elongation_"):
        return "strain_" + b.column.split("_")[1], b.curve.gauge_length_m
    return b.column, 1.0


def _kawabata_jacobian(b: _Block, scene: Scene, params) -> np.ndarray:
    yarn, other = _yarns(b.curve.yarn, scene)
    c, k, lc = yarn.kawabata_C_m, yarn.kawabata_K_m_per_N, other.diameter_m
    n = b.load
    e = np.exp(-k * n / lc)
    crossing = "weft" if b.curve.yarn == "warp" else "warp"
    by_key = {f"{b.curve.yarn}.kawabata_C_m": -np.expm1(-k * n / lc),
              f"{b.curve.yarn}.kawabata_K_m_per_N": c * e * n / lc,
              f"{crossing}.diameter_m": -c * e * k * n / lc**2}
    return np.stack([by_key.get(key, np.zeros_like(n)) for key in params], axis=1)


def _blocks(scene: Scene, curves: list[Curve], params: list[str], noise) -> list[_Block]:
    blocks = []
    noise = dict(noise or {})
    for column, sigma in noise.items():
        if not (math.isfinite(sigma) and sigma > 0):
            raise FitError(f"the noise of {column} must be a positive number (got {sigma})")
    used = set()
    for c in curves:
        if c.kind == "tensile" and c.load_column == "force_warp_N" \
                and "weave.warp_spacing_m" in params:
            raise FitError(f"{c.source}: the load per yarn of a sample's force depends on "
                           "weave.warp_spacing_m; give load_warp_N to fit the spacing")
        if c.kind == "tensile" and scene.domain.kind not in ("auto", "unit-cell"):
            raise FitError(f"{c.source}: a fit evaluates tensile curves on the periodic unit "
                           f"cell; the scene's domain.kind is {scene.domain.kind!r}")
        load = np.asarray(c.load, float)
        if c.load_column == "force_warp_N":
            load = load * scene.weave.warp_spacing_m / c.sample_width_m
        for column, values in c.measured.items():
            data = np.asarray(values, float)
            sigma = noise.get(column, c.noise.get(column))
            used.add(column)
            estimated = sigma is None
            if estimated:
                scale = float(np.sqrt(np.mean(data**2)))
                sigma = scale if scale > 0 else 1.0
            blocks.append(_Block(c, column, data, load, float(sigma), estimated))
    unknown = sorted(set(noise) - used)
    if unknown:
        raise FitError(f"--noise {unknown[0]}: no measured column of that name in the data")
    n = sum(len(b.data) for b in blocks)
    if n <= len(params):
        raise FitError(f"{n} data points cannot fit {len(params)} parameters")
    return blocks


def fit(scene: Scene, data, params, *, noise: dict[str, float] | None = None,
        tol: float = DEFAULT_TOL, fit_tol: float = 1e-10, bound_factor: float = 1e3,
        max_evaluations: int = 100) -> FitResult:
    """Fit the scene constants ``params`` (dotted keys, start = the scene's values) to
    ``data`` (curves of :mod:`woven_nlp.fitting.fit_data`, or paths of CSV files).

    ``noise``: {column: σ} overriding the data's stated noise; columns without
    one have σ estimated from the residuals. ``fit_tol``: the solver's ftol,
    xtol and gtol; ``bound_factor`` F: each p within [p_start/F, p_start·F];
    ``max_evaluations``: model evaluations before the fit stops unconverged.
    """
    try:
        from scipy.optimize import least_squares
    except ImportError:  # pragma: no cover - scipy is the `fit` extra
        raise FitError("fitting needs scipy: pip install 'woven_nlp[fit]'") from None
    t0 = time.perf_counter()
    params = check_parameters(scene, params)
    if isinstance(data, (Curve, str, Path)):
        data = [data]
    curves = [c if isinstance(c, Curve) else read_curve(c) for c in data]
    if not curves:
        raise DataError("no data given")
    blocks = _blocks(scene, curves, params, noise)
    model = _Model(scene, blocks, params, tol)
    start = np.array([scene_value(scene, k) for k in params])
    with np.errstate(divide="ignore", invalid="ignore"):
        theta0 = np.log(start)
    if not np.all(np.isfinite(theta0)):
        raise FitError("every fit parameter must start at a positive value")
    bounds = (theta0 - math.log(bound_factor), theta0 + math.log(bound_factor))
    try:
        r0 = model.residuals(theta0)
    except (_ModelFailed, SceneError) as exc:
        raise FitError(f"the model cannot be evaluated at the start: {exc}") from None
    penalty = 1e3 * max(1.0, float(np.max(np.abs(r0))))
    failure = []

    best = {"cost": math.inf, "theta": theta0}

    def fun(theta):
        try:
            r = model.residuals(theta)
            cost = 0.5 * float(r @ r)
            if cost < best["cost"]:
                best.update(cost=cost, theta=np.array(theta, float))
            return r
        except (_ModelFailed, SceneError) as exc:
            log.info("trial point rejected: %s", exc)
            return np.full(r0.size, penalty)

    def jac(theta):
        try:
            return model.jacobian(theta)
        except _ModelFailed as exc:
            failure.append(str(exc))
            raise

    theta, n_p, n = theta0, len(params), r0.size
    converged, message, iterations = False, "", 0
    for rnd in range(MAX_REWEIGHTS + 1):
        if rnd and model.evaluations >= max_evaluations:
            break  # the weights of the last converged pass stand
        try:
            res = least_squares(fun, theta, jac=jac, bounds=bounds, method="trf",
                                ftol=fit_tol, xtol=fit_tol, gtol=fit_tol,
                                max_nfev=max(1, max_evaluations - model.evaluations))
        except _ModelFailed:
            theta, converged, message = best["theta"], False, f"stopped: {failure[-1]}"
            break
        theta, converged, message = res.x, res.status > 0, res.message
        iterations += res.njev
        log.info("fit pass %d: %s (%d evaluations)", rnd + 1, res.message, res.nfev)
        if not converged or not any(b.estimated for b in blocks):
            break
        changed = _reestimate(model, theta, blocks, n_p, n)
        if not changed or len(blocks) == 1:
            break
    estimated = any(b.estimated for b in blocks)
    if estimated:  # σ from the residuals at the reported point (idempotent after a pass)
        _reestimate(model, theta, blocks, n_p, n)
    state = model._state(theta)
    try:
        jw = model.jacobian(theta)
    except _ModelFailed as exc:  # no error bars without a derivative: all undetermined
        jw = np.zeros((n, n_p))
        message = f"{message}; no Jacobian at the best point: {exc}"
    dof = n - n_p
    st = statistics(jw, estimated, dof)
    fitted = state["scene"].with_values({"name": f"{scene.name}-fit" if converged
                                         else f"{scene.name}-best-unconverged"})
    curves_out = [{"source": b.curve.source, "column": b.column,
                   "load_column": b.curve.load_column if b.curve.load_column != "force_warp_N"
                   else "load_warp_N", "load": b.load, "data": b.data, "model": m,
                   "sigma": b.sigma, "sigma_estimated": b.estimated, "kind": b.curve.kind,
                   "yarn": b.curve.yarn}
                  for b, m in zip(blocks, state["model"])]
    notes = [f"{c.source}: {', '.join(c.ignored)} not fitted (the same deformation as "
             f"{', '.join(c.measured)})" for c in curves if c.ignored]
    for key, t, lo, hi in zip(params, theta, *bounds):
        if min(t - lo, hi - t) < 1e-9:
            notes.append(f"{key} ended at its bound (start × {bound_factor:g}^±1): its "
                         "interval is not a confidence interval")
    return FitResult(scene=fitted, start_scene=scene, params=params, start=start,
                     values=np.exp(theta), stats=st, curves=curves_out, converged=converged,
                     message=message, iterations=iterations, evaluations=model.evaluations,
                     jacobians=model.jacobians, sweeps=model.sweeps,
                     wall_seconds=time.perf_counter() - t0, notes=notes)


def _reestimate(model: _Model, theta, blocks, n_p: int, n: int) -> bool:
    """σ_c² = RSS_c/(n_c − n_p·n_c/n) for every estimated block; True if one changed."""
    state = model._state(theta)
    changed = False
    for b, m in zip(blocks, state["model"]):
        if not b.estimated:
            continue
        dof = len(b.data) * (1.0 - n_p / n)
        sigma = math.sqrt(float(np.sum((m - b.data) ** 2)) / dof)
        # floor: rounding of the data themselves (a noise-free fit leaves ~1e-16 relative)
        sigma = max(sigma, 1e-15 * float(np.max(np.abs(b.data))), 1e-300)
        changed |= abs(sigma - b.sigma) > REWEIGHT_RTOL * b.sigma
        b.sigma = sigma
    return changed


def model_curve_text(scene: Scene, loads, columns=("du_warp_m", "du_weft_m"),
                     noise_fraction: float = 0.0, rng=None, header=()) -> str:
    """A tensile curve of the model itself, as a data file :func:`fit` reads: the sweep's
    ``columns`` at exactly ``loads``, each with Gaussian noise of ``noise_fraction`` × its
    largest value (σ stated in the header as ``noise_<column>``; ``rng`` a numpy
    Generator), after the ``header`` lines (``key = value``)."""
    result = sweep(scene, loads=loads, progress=False)
    lines = [f"# {h}" for h in header]
    cols = {"load_warp_N": result["load_warp_N"]}
    for name in columns:
        sigma = noise_fraction * float(np.max(np.abs(result[name])))
        cols[name] = result[name] + (rng.normal(0.0, sigma, len(loads)) if sigma else 0.0)
        if sigma:
            lines.append(f"# noise_{name} = {sigma!r}")
    lines.append(",".join(cols))
    lines += [",".join(repr(float(v)) for v in row) for row in zip(*cols.values())]
    return "\n".join(lines) + "\n"
