"""Hard cases: where solvers break. Each test names the behaviour the model must have.

(One increment 0 → 20 N equal to fifty is tests/test_loadpath.py::
test_path_independence_one_increment_equals_fifty.)
"""

import re

import casadi as ca
import numpy as np
import pytest

from physics_support import GLASS, EvaluationLog, run, scene
from woven_nlp.loading.loadpath import SweepError, build_problem, sweep
from woven_nlp.numerics.nlp import ipopt_options
from woven_nlp.scene.schema import SceneError


def test_evaluation_error_counter_sees_nan(tmp_path):
    """The counter used below detects IPOPT's evaluation errors (a test that can fail)."""
    x = ca.SX.sym("x")
    log = EvaluationLog(tmp_path / "ipopt.log")
    opts = {**ipopt_options(warm=False), **log.options()}
    solver = ca.nlpsol("toy", "ipopt", {"x": x, "f": (x - 3) ** 2 + ca.sqrt(2 - x)}, opts)
    solver(x0=0.0)  # the minimiser x = 3 lies where sqrt(2 − x) is NaN
    text = log.path.read_text()
    assert len([ln for ln in text.splitlines() if re.search(log.PATTERN, ln, re.I)]) > 0


@pytest.mark.parametrize("points", [1, 15])
def test_kawabata_saturation_no_nan_and_rigid_section_limit(points, saturated_runs, check):
    """C = 1e-9 m, glass to 200 N: IPOPT never evaluates NaN/inf; N → the rigid-section N."""
    (problem, sat, log), (_, rigid) = saturated_runs[points]
    assert sat.complete and rigid.complete
    assert log.solves >= 20
    check("IPOPT evaluation errors and nan/inf iterates (count)", log.errors, 0)
    # d ≤ C = 1 nm against R = 0.29 mm: the sections are rigid to 3e-6 in the gap
    err = abs(sat["reaction_N"][-1] / rigid["reaction_N"][-1] - 1)
    check("reaction at 200 N vs rigid sections", err, 5e-3)


@pytest.mark.parametrize("points", [1, 15])
def test_very_large_load_spends_the_crimp_and_never_more(points, check):
    """Glass to 500 N: Δu_flex ≤ n (S − X⁰) (cos θ ≤ 1) and tends to it."""
    _, r = run(scene(contact__points=points, load__warp_max_N=500.0, load__steps=20))
    assert r.complete
    n_half_waves = r.scene.weave.weft_count
    excess = n_half_waves * (r.arc_lengths_m[0] - r.rest_projection_m[0])
    spent = r["du_warp_flex_m"] / excess
    check("max Δu_flex / (n (S − X⁰)) − 1 (must not exceed 0)", max(np.max(spent) - 1, 0.0), 1e-12)
    remaining = 1 - spent[1:]
    assert np.all(np.diff(remaining) < 0)  # the crimp is spent monotonically
    # an almost straight yarn keeps slopes ~ N/P: the rest falls at least like 1/P
    half, full = remaining[9], remaining[19]  # 250 N, 500 N
    assert full < 0.5 * half
    check("crimp left unspent at 500 N (fraction of S − X⁰)", full, 2e-3)


def test_biaxial_crimp_interchange_follows_the_tensions(check):
    """α = 1: equal crimps; α = 2: the weft, pulled harder, straightens more;
    α = 0: the weft gains crimp (the waviness of the current arc, crimp_arc_*)."""
    runs = {a: run(scene(contact__points=15, load__steps=8, load__biaxial_ratio=a))[1]
            for a in (0.0, 1.0, 2.0)}
    assert all(r.complete for r in runs.values())
    eq = runs[1.0]
    check("α = 1: crimp_warp vs crimp_weft", np.max(np.abs(eq["crimp_arc_warp"] - eq["crimp_arc_weft"])),
          1e-9)
    # statics at the shared crossing: N = k(P) h with k growing with the tension,
    # so the yarn with the larger tension has the smaller rise, hence crimp
    two = runs[2.0]
    gap = two["crimp_arc_warp"][1:] - two["crimp_arc_weft"][1:]
    check("α = 2: crimp_weft − crimp_warp at loaded increments (must be < 0)",
          max(0.0, -np.min(gap)), 0.0)
    assert np.min(gap) > 0
    one = runs[0.0]
    assert np.all(np.diff(one["crimp_arc_warp"]) < 0) and np.all(np.diff(one["crimp_arc_weft"]) > 0)
    assert np.all(np.diff(one["du_weft_m"]) < 0)  # the free weft shortens as it crimps


def test_stiff_weft_bends_as_a_linear_beam(check):
    """α = 0, weft 1000× stiffer in bending (punctual): the weft hardly rises, exactly as a beam.

    The weft between two zero-moment midpoints is a simply supported span
    s = X_we under the crossing force N at its middle: rise h = 2 · N s³/(48 B)
    (slopes ~1e-2, so linear theory holds to ~1e-4).
    """
    b = 1000 * GLASS.weft.bending_stiffness_Nm2
    _, r = run(scene(contact__points=1, load__steps=10, weft__bending_stiffness_Nm2=b))
    assert r.complete
    worst = 0.0
    for st in r.states:
        v = st.values
        beam = v["reaction_N"] * v["projected_weft_m"] ** 3 / (24 * b)
        worst = max(worst, abs(v["rise_weft_m"] / beam - 1))
    # the 12-segment chain under a point load: 1.5 % measured against the sine series
    # (48 segments: 2e-3), second order in the segment length
    check("weft rise vs N s³/(24 B)", worst, 3e-2)
    # the waviness (current arc): the stiff weft is stretched more than it rises, so
    # its ISO crimp S/X − 1 falls while its arc crimp rises
    assert np.all(np.diff(r["crimp_arc_weft"]) > 0) and np.all(np.diff(r["crimp_arc_warp"]) < 0)


def test_stiff_weft_distributed_contact_says_hertz_has_no_solution():
    """The same with NR = 15: the warp wraps the flat weft tighter than its section
    (crimp curvature > 2/D), a conformal contact Hertz cannot describe: say so."""
    b = 1000 * GLASS.weft.bending_stiffness_Nm2
    with pytest.raises(SweepError, match="Hertz solution does not exist"):
        sweep(scene(contact__points=15, load__steps=2, weft__bending_stiffness_Nm2=b))


def test_nearly_jammed_weave_converges_and_overtight_is_rejected(check):
    d = GLASS.warp.diameter_m
    tight = dict(weave__warp_spacing_m=1.05 * d, weave__weft_spacing_m=1.05 * d)
    _, r = run(scene(contact__points=1, load__steps=5, **tight))
    assert r.complete
    check("rest projection vs spacing (1.05 D)",
          abs(r.rest_projection_m[0] / (1.05 * d) - 1), 1e-10)
    assert r.rest_crimp[0] > 0.3  # the yarn wraps the crossing yarn
    # the crimp curvature exceeds what Hertz allows: the rows say so, a is NaN
    assert all(row["status"] == "converged; no Hertz ellipse" for row in r.rows)
    with pytest.raises(SweepError, match="Hertz solution does not exist"):
        sweep(scene(contact__points=15, load__steps=2, **tight))
    # tighter than can be woven: rejected when the scene is made, before any solve
    with pytest.raises(SceneError, match="cannot be woven"):
        scene(weave__warp_spacing_m=0.99 * d)


def test_many_contact_points_converge_to_the_default(check):
    """NR = 51 converges; NR = 15, 31, 51 converge monotonically (claim 8: 15 points suffice)."""
    res = {nr: run(scene(contact__points=nr, load__steps=2))[1] for nr in (15, 31, 51)}
    assert all(r.complete for r in res.values())
    for col in ("du_warp_m", "reaction_N", "contact_a_m"):
        v = [res[nr][col][-1] for nr in (15, 31, 51)]
        assert abs(v[2] - v[1]) < abs(v[1] - v[0])  # differences shrink with NR
        assert (v[2] - v[1]) * (v[1] - v[0]) > 0  # monotone
    err = abs(res[51]["reaction_N"][-1] / res[15]["reaction_N"][-1] - 1)
    check("reaction NR = 51 vs NR = 15 at 20 N", err, 1e-3)


@pytest.mark.parametrize("points", [1, 15])
def test_four_segments_converge_within_their_discretisation_error(points, check):
    """Error ∝ h²: the 4-segment error is ≈ 9× the 12-segment one (Richardson from 12, 24)."""
    du = {n: run(scene(contact__points=points, load__steps=4,
                       discretization__segments_per_half_wave=n))[1]["du_warp_m"][-1]
          for n in (4, 12, 24)}
    e12 = (du[12] - du[24]) * 4 / 3  # Richardson estimate of the 12-segment error
    predicted = 8 * e12  # du4 − du12 ≈ (9 − 1) e12
    ratio = (du[4] - du[12]) / predicted
    # measured ≈ 0.9: 4 segments are pre-asymptotic; a factor 2 either way is second order
    check("|log₂((du₄ − du₁₂) / (8 e₁₂))|, e₁₂ by Richardson", abs(np.log2(ratio)), 1.0)


def test_contact_that_would_pull_opens(check):
    """Unilateral contact (docs/model.md §3): where a bilateral contact would pull (N < 0), it opens.

    The contact offset R_wa + R_we is made negative through the NLP's diameter
    parameters (EA depends on D²: unchanged): straight yarns then clear each
    other. The bilateral solution (g = 0) must pull, N < 0; the model's
    unilateral one opens, N = 0, g > 0, and has the lower energy.
    """
    sc = scene(contact__points=1, contact__compression=False, load__steps=1, load__warp_max_N=2.0)
    problem = build_problem(sc)
    sweep(sc, problem=problem)  # rest state: arc lengths and rest projections
    m = problem.model
    p = problem.parameters(2.0, 0.0, np.zeros(2))
    for name in ("warp.diameter_m", "weft.diameter_m"):
        from woven_nlp.model.energy import PARAMETERS
        p[PARAMETERS.index(name)] *= -1
    x0 = problem.initial_guess()
    uni = problem.solver.solve(p, x0)
    bilateral = ca.nlpsol("bilateral", "ipopt", {"x": m.x, "p": m.p, "f": m.f, "g": m.g},
                          ipopt_options(warm=False))
    bi = bilateral(x0=x0, p=p, lbx=m.lbx, ubx=m.ubx, lbg=0.0, ubg=0.0)
    assert uni.success and bilateral.stats()["success"]
    gap = float(ca.Function("g", [m.x, m.p], [m.g])(uni.x, p))
    n_bi = -float(bi["lam_g"])
    assert n_bi < 0  # bonded, the contact would pull
    assert gap > 0  # unilateral: it opened
    assert uni.objective < float(bi["f"])
    check("unilateral N where bilateral N < 0 (|N| [N])", abs(uni.lam_g[0]), 1e-8)


def test_repeated_runs_give_bit_identical_csvs(tmp_path, check):
    sc = scene(contact__points=15, load__steps=6)
    comp = scene(contact__points=1, load__steps=4, load__warp_max_N=-2.5)
    differing = 0
    for k, s in enumerate((sc, comp)):
        paths = [tmp_path / f"run{k}-{i}.csv" for i in range(2)]
        for path in paths:
            sweep(s).to_csv(path, timings=False)  # a fresh model and solver each time
        a, b = (p.read_bytes() for p in paths)
        differing += sum(x != y for x, y in zip(a, b)) + abs(len(a) - len(b))
    check("bytes differing between two runs' CSVs", differing, 0)
