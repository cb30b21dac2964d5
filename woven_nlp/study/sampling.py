"""The variants of a study: a grid, a Latin hypercube, a Monte Carlo sample, or a table.

Every random draw comes from ``numpy.random.default_rng(seed)``, the keys drawn
in file order, so a study file names its variants exactly.

* grid: the Cartesian product of each key's levels (study_file.Variation.grid_levels),
  the last key varying fastest;
* lhs (Latin hypercube, n = samples): for each key a random permutation π of
  0..n−1 and u_i = (π_i + U_i)/n, U_i ~ U(0, 1), so each of the n equal-probability
  strata holds one sample; x_i = F⁻¹(u_i), with F the key's distribution
  (values: the ⌊u·m⌋-th of its m values);
* monte-carlo: n independent draws of each key from its distribution
  (values: uniform choice);
* distributions: uniform(low, high); normal(mean, std); lognormal with the given
  mean m and standard deviation s of the quantity itself,
  σ² = ln(1 + s²/m²), μ = ln m − σ²/2, x = exp(μ + σ z).
"""

from __future__ import annotations

import itertools
import math
from statistics import NormalDist

import numpy as np

from .study_file import Study, Variation


def _lognormal(v: Variation) -> tuple[float, float]:
    """(μ, σ) of ln x for the mean and standard deviation of x."""
    sigma2 = math.log1p((v.std / v.mean) ** 2)
    return math.log(v.mean) - 0.5 * sigma2, math.sqrt(sigma2)


def _inverse_cdf(v: Variation, u: np.ndarray) -> list:
    """x = F⁻¹(u) of the key's distribution, u in (0, 1)."""
    if v.distribution is None:
        m = len(v.values)
        return [v.values[min(int(ui * m), m - 1)] for ui in u]
    if v.distribution == "uniform":
        return [float(v.low + ui * (v.high - v.low)) for ui in u]
    z = [NormalDist().inv_cdf(float(ui)) for ui in u]
    if v.distribution == "normal":
        return [float(v.mean + v.std * zi) for zi in z]
    mu, sigma = _lognormal(v)
    return [float(math.exp(mu + sigma * zi)) for zi in z]


def _draw(v: Variation, rng: np.random.Generator, n: int) -> list:
    if v.distribution is None:
        return [v.values[int(i)] for i in rng.integers(0, len(v.values), n)]
    if v.distribution == "uniform":
        return [float(x) for x in rng.uniform(v.low, v.high, n)]
    if v.distribution == "normal":
        return [float(x) for x in rng.normal(v.mean, v.std, n)]
    mu, sigma = _lognormal(v)
    return [float(x) for x in rng.lognormal(mu, sigma, n)]


def variants(study: Study) -> list[dict]:
    """The study's variants in order: a dict of dotted scene key -> value for each."""
    if study.table is not None:
        return [dict(row) for row in study.table]
    keys = [v.key for v in study.vary]
    if study.method == "grid":
        return [dict(zip(keys, combo))
                for combo in itertools.product(*(v.grid_levels() for v in study.vary))]
    rng = np.random.default_rng(study.seed)
    n = study.samples
    columns = []
    for v in study.vary:
        if study.method == "lhs":
            u = (rng.permutation(n) + rng.random(n)) / n
            u = np.clip(u, np.nextafter(0.0, 1.0), np.nextafter(1.0, 0.0))
            columns.append(_inverse_cdf(v, u))
        else:
            columns.append(_draw(v, rng, n))
    return [dict(zip(keys, row)) for row in zip(*columns)]
