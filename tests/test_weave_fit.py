"""A fit on a weave other than plain (woven_nlp.fit on a twill's repeat).

The curve is the model's own (a sweep of the true twill); the fit starts a factor 1.5
away and must return the hidden constant, and its error bar, with the noise level
given, must be the delta method's on a Jacobian of central differences of whole sweeps
(nothing of the sensitivities shared).
"""

import math
from statistics import NormalDist

import numpy as np

from woven_nlp import fit, sweep

from fit_curves import LOADS_N, pet_scene, tensile_csv

KEY = "warp.bending_stiffness_Nm2"
#: a 2/2 twill of 8 warps × 4 wefts, solved on one repeat (4 × 4) standing for two warps
#: per warp; PET's warp and weft differ in every constant and in their spacings
TWILL = {"weave.pattern": "twill-2/2", "weave.warp_count": 8, "weave.weft_count": 4,
         "discretization.segments_per_half_wave": 6, "load.biaxial_ratio": 0.4}
#: the noise levels stated for the fit (m): the intervals follow from them alone
SIGMA = {"du_warp_m": 2e-6, "du_weft_m": 1e-6}


@pytest.mark.conformance("fit", "2/2 twill")
def test_twill_fit_recovers_a_hidden_constant_with_its_interval(tmp_path):
    truth = pet_scene(**TWILL)
    path = tensile_csv(truth, tmp_path / "twill.csv")
    true = truth.warp.bending_stiffness_Nm2
    res = fit(truth.with_values({KEY: 1.5 * true}), [path], [KEY], noise=SIGMA)
    assert res.converged, res.message
    # noise-free model curve, sweeps to KKT tol 1e-10: the constant follows to ~1e-8
    np.testing.assert_allclose(res.values, [true], rtol=1e-6)
    assert list(res.identifiable) == [True]
    assert {c["column"] for c in res.curves} == set(SIGMA)
    # se(ln p) = 1/√(Σ_i (p ∂y_i/∂p / σ_i)²), ∂y/∂p by central differences of sweeps
    h = 1e-4 * true
    up, down = (sweep(truth.with_values({KEY: true + s}), loads=LOADS_N, progress=False)
                for s in (h, -h))
    assert up.domain == "periodic-patch"
    weighted = np.concatenate([true * (up[c] - down[c]) / (2 * h) / s for c, s in SIGMA.items()])
    se_log = 1.0 / math.sqrt(np.sum(weighted**2))
    np.testing.assert_allclose(res.stats.std_error_log, [se_log], rtol=1e-5)
    q = NormalDist().inv_cdf(0.975)  # every σ given: the normal quantile
    assert abs(res.stats.quantile - q) <= 1e-12 * q
    low, high = res.ci95
    np.testing.assert_allclose([low[0], high[0]],
                               res.values[0] * np.exp(np.array([-q, q]) * se_log), rtol=1e-9)
    assert low[0] < true < high[0]
    res.to_csv(tmp_path / "fit.csv")
    header, row = (tmp_path / "fit.csv").read_text().splitlines()[:2]
    assert header == "parameter,start,value,std_error,ci95_low,ci95_high,identifiable"
    cells = row.split(",")
    assert cells[0] == KEY and cells[-1] == "true"
    np.testing.assert_allclose([float(c) for c in cells[1:6]],
                               [1.5 * true, res.values[0], res.std_error[0], low[0], high[0]],
                               rtol=1e-15)
