"""The energy NLP of the unit cell and its load sweep (issue: the energy NLP).

Each test compares with something independent of the code under test: the
symbolic Lagrangian gradient evaluated here, the Kawabata closed form, a
symmetry of the physics, a second load path, or a discretisation order.
"""

import numpy as np
import pytest

from woven_nlp.scene import presets
from woven_nlp.physics.kawabata import force_from_compression
from woven_nlp.numerics.kkt import lagrangian_gradient
from woven_nlp.loading.loadpath import build_problem, sweep
from woven_nlp.numerics.nlp import DEFAULT_TOL

GLASS = presets.get("glass-case1")
CARBON = presets.get("carbon-case1")


def scene(base=GLASS, **values):
    return base.with_values({k.replace("__", "."): v for k, v in values.items()})


@pytest.fixture(scope="module", params=[1, 15], ids=["1R", "15R"])
def glass_run(request):
    sc = scene(contact__points=request.param, load__steps=20)
    problem = build_problem(sc)
    return problem, sweep(sc, problem=problem)


def test_lagrangian_gradient_vanishes_at_every_increment(glass_run):
    problem, result = glass_run
    grad = lagrangian_gradient(problem.model)  # from the expressions, not IPOPT's report
    for st in result.states:
        p = problem.parameters(st.load_warp, st.load_weft, st.semi_axes)
        g = np.asarray(grad(st.solution.x, p, st.solution.lam_g)).ravel() + st.solution.lam_x
        # IPOPT's tolerance is on its scaled NLP; 100× covers its internal scaling
        assert np.max(np.abs(g)) < 100 * DEFAULT_TOL
        lam = st.solution.lam_x[problem.model.slices["compression"]]
        assert np.all(lam >= 0)  # only the upper (log-limit) bound can push


def test_reaction_is_the_kawabata_force_of_the_compression(glass_run):
    problem, result = glass_run
    sc = problem.scene
    c, k, lc = sc.warp.kawabata_C_m, sc.warp.kawabata_K_m_per_N, sc.weft.diameter_m
    for row, st in zip(result.rows, result.states):
        z = st.solution.lam_x[problem.model.slices["compression"]][0]
        kaw = force_from_compression(row["compression_warp_m"], c, k, lc)
        # stationarity in xi:  N C = dU_c/dxi + z  ->  N = N_kawabata(d) + z/C (NLP units, L = spacing)
        bound_share = z * problem.model.length_unit_m / c
        # tolerance: the stationarity tolerance in the xi direction, magnified by L/C
        tol = 100 * DEFAULT_TOL * problem.model.length_unit_m / c
        assert row["reaction_N"] == pytest.approx(kaw + bound_share, abs=tol)
        if bound_share < 1e-6 * row["reaction_N"]:  # not saturated: the law itself holds
            assert row["reaction_N"] == pytest.approx(kaw, rel=1e-5)


def test_unsaturated_compression_follows_kawabata_tightly():
    # K 100x smaller: K N / L_c < 1, far from the log limit
    sc = scene(contact__points=15, load__steps=10, warp__kawabata_K_m_per_N=2.32e-5,
               weft__kawabata_K_m_per_N=2.32e-5)
    r = sweep(sc)
    kaw = [force_from_compression(d, 0.3e-6, 2.32e-5, 0.58e-3) for d in r["compression_warp_m"]]
    np.testing.assert_allclose(kaw, r["reaction_N"], rtol=1e-6)


@pytest.mark.parametrize("points", [1, 15])
def test_identical_yarns_equibiaxial_are_equal(points):
    r = sweep(scene(contact__points=points, load__steps=8, load__biaxial_ratio=1.0))
    for a, b in (("du_warp_m", "du_weft_m"), ("du_warp_flex_m", "du_weft_flex_m"),
                 ("compression_warp_m", "compression_weft_m"), ("crimp_warp", "crimp_weft"),
                 ("contact_a_m", "contact_b_m")):
        np.testing.assert_allclose(r[a], r[b], rtol=1e-7, atol=1e-15)


@pytest.mark.parametrize("points", [1, 15])
def test_swapping_warp_and_weft_swaps_the_results(points):
    g, c = GLASS, CARBON
    common = {"contact.points": points, "load.steps": 6}
    a = g.with_values({**common, "weft.diameter_m": c.weft.diameter_m,
                       "weft.bending_stiffness_Nm2": c.weft.bending_stiffness_Nm2,
                       "weft.tensile_modulus_Pa": c.weft.tensile_modulus_Pa,
                       "weft.transverse_modulus_Pa": c.weft.transverse_modulus_Pa,
                       "weft.kawabata_K_m_per_N": c.weft.kawabata_K_m_per_N,
                       "weave.weft_spacing_m": 1.5e-3, "weave.weft_count": 12,
                       "load.warp_max_N": 10.0, "load.biaxial_ratio": 0.5})
    b = a.with_values({**{f"warp.{k}": getattr(a.weft, k) for k in vars(a.weft)},
                       **{f"weft.{k}": getattr(a.warp, k) for k in vars(a.warp)},
                       "weave.warp_spacing_m": a.weave.weft_spacing_m,
                       "weave.weft_spacing_m": a.weave.warp_spacing_m,
                       "weave.warp_count": a.weave.weft_count,
                       "weave.weft_count": a.weave.warp_count,
                       "load.warp_max_N": 5.0, "load.biaxial_ratio": 2.0})
    ra, rb = sweep(a), sweep(b)
    pairs = [("du_warp_m", "du_weft_m"), ("du_warp_flex_m", "du_weft_flex_m"),
             ("du_warp_ext_m", "du_weft_ext_m"), ("strain_warp", "strain_weft"),
             ("contact_a_m", "contact_b_m"), ("compression_warp_m", "compression_weft_m"),
             ("crimp_warp", "crimp_weft"), ("load_warp_N", "load_weft_N")]
    for x, y in pairs:
        np.testing.assert_allclose(ra[x], rb[y], rtol=1e-6, atol=1e-14, err_msg=x)
        np.testing.assert_allclose(ra[y], rb[x], rtol=1e-6, atol=1e-14, err_msg=y)
    for col in ("reaction_N", "contact_area_m2", "energy_bending_J", "energy_extension_J",
                "work_external_J"):
        np.testing.assert_allclose(ra[col], rb[col], rtol=1e-6, atol=1e-14, err_msg=col)


def test_zero_load_interlacing_force_and_half_the_crimp_height_each():
    d = GLASS.warp.diameter_m
    r = sweep(scene(contact__points=1, contact__compression=False, load__steps=1))
    rest = r.states[0].values
    assert rest["reaction_N"] > 0  # N1: the woven state is held by the contacts
    # rigid punctual contact: the crowns touch exactly, each yarn rises D
    assert rest["rise_warp_m"] == pytest.approx(d, rel=1e-9)
    assert rest["rise_weft_m"] == pytest.approx(d, rel=1e-9)

    r = sweep(scene(contact__points=15, contact__compression=False, load__steps=1))
    rest, st = r.states[0].values, r.states[0]
    assert rest["rise_warp_m"] == pytest.approx(rest["rise_weft_m"], rel=1e-9)
    # distributed: the crown stands above D/2 by the Hertz-weighted depth of the
    # patch points, ≈ κ a² E[ξ²]/2 = κ a²/10 for the Hertz weights (E[ξ²] = 1/5)
    kappa = problem_curvature(r)
    excess = 0.5 * rest["rise_warp_m"] - 0.5 * d
    assert excess == pytest.approx(kappa * st.semi_axes[0] ** 2 / 10, rel=0.25)


def problem_curvature(result):
    problem = build_problem(result.scene)
    st = result.states[0]
    problem.arc_lengths, problem.rest_projection = result.arc_lengths_m, result.rest_projection_m
    p = problem.parameters(0.0, 0.0, st.semi_axes)
    return float(problem.model.curvature(st.solution.x, p)[0][0])


@pytest.mark.parametrize("points", [1, 15])
def test_path_independence_one_increment_equals_fifty(points):
    one = sweep(scene(contact__points=points, load__steps=1))
    fifty = sweep(scene(contact__points=points, load__steps=50))
    for col in ("du_warp_m", "du_warp_flex_m", "du_weft_m", "reaction_N", "contact_a_m",
                "contact_b_m", "energy_bending_J", "energy_extension_J", "crimp_warp"):
        # both end states are converged to the NLP tolerance and the patch to 1e-9
        assert one[col][-1] == pytest.approx(fifty[col][-1], rel=1e-7), col


@pytest.mark.parametrize("points", [1, 15])
def test_refinement_is_second_order(points):
    # The chain is a midpoint rule for the elastica: error ∝ h², so doubling the
    # segments divides the error by 4. Reference: 8× finer than the finest level.
    levels = [8, 16, 32]
    ref = sweep(scene(contact__points=points, load__steps=4,
                      discretization__segments_per_half_wave=256))
    errs = []
    for n in levels:
        r = sweep(scene(contact__points=points, load__steps=4,
                        discretization__segments_per_half_wave=n))
        errs.append(abs(r["du_warp_m"][-1] / ref["du_warp_m"][-1] - 1))
    rates = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all(np.abs(rates - 2.0) < 0.3), rates


def test_glass_flexural_is_J_shaped_extensional_nearly_linear(glass_run):
    _, r = glass_run
    p, flex, ext = r["load_warp_N"], r["du_warp_flex_m"], r["du_warp_ext_m"]
    assert np.all(np.diff(flex) > 0)
    assert np.all(np.diff(flex, 2) < 0)  # concave in load: fast uncrimping first
    # extension ≈ P S / EA; its only nonlinearity is cos θ → 1 as the yarn straightens
    chord = p * ext[-1] / p[-1]
    assert np.max(np.abs(ext - chord)) < 0.02 * ext[-1]


def test_ledger_closes_and_patch_work_vanishes_for_punctual(glass_run):
    problem, r = glass_run
    u = r.total_energy_J
    # trapezoid rule over 20 steps: O(ΔP²), dominated by the first step where
    # dΔu/dP is largest (the second-order rate itself is tested in test_ledger)
    assert np.max(np.abs(r.ledger_error())) < 1e-2 * np.max(u - u[0])
    if not problem.distributed:
        assert np.all(r["work_patch_J"] == 0.0)
    else:
        assert r["work_patch_J"][-1] != 0.0


def test_failure_keeps_only_converged_increments():
    # glass buckles near -1.9 N (tests/physics/test_compression_stability.py)
    r = sweep(scene(contact__points=1, load__warp_max_N=-50.0, load__steps=1))
    assert not r.complete and r.failed_load_N is not None
    assert "P_warp" in r.stopped
    assert all(row["status"].startswith("converged") for row in r.rows)
    assert len(r.rows) == 1  # only the rest state converged
    assert r.rows[-1]["status"].endswith("sweep stopped after this row")
