"""The qualitative claims of the paper's Section 5 (docs/model.md §10), one test each, on the presets.

Each test asserts a property (monotone, concave, ordered, converging, or a
closed form such as P·S/EA or the Hertz scaling a ∝ (N k)^(1/3)), never a
number copied from a run. Where the model refutes a claim, the test asserts
what the model does and docs/paper-results.md says so.

Settings: 10 increments over the presets' 0 … 20 N per warp yarn, 24
segments per half-wave (the default 12 has a discretisation error of ~1e-3
of Δu, larger than the 1R/15R difference of claims 5–6), 48 segments (and 5
increments) where a mesh check or the NR convergence needs it. Sweeps are
shared through a cache.
"""

import csv
import functools
import importlib.util
import logging
import math
from pathlib import Path

import numpy as np
import pytest

import woven_nlp

from strict_csv import read_strict

STEPS = 10
SEGMENTS = 24
FINE = 48
FINE_STEPS = 5  # the mesh and NR checks need fewer load points, not fewer properties
GLASS, CARBON = ("glass-case1", "glass-case2"), ("carbon-case1", "carbon-case2")
FAMILIES = {"glass": GLASS, "carbon": CARBON}
SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "reproduce_paper.py"


@functools.lru_cache(maxsize=None)
def _sweep(name, points, segments, steps, overrides):
    scene = woven_nlp.presets.get(name).with_values({
        "contact.points": points, "load.steps": steps,
        "discretization.segments_per_half_wave": segments, **dict(overrides)})
    result = woven_nlp.sweep(scene, progress=False)
    assert result.complete, result.stopped
    return result


def run(name, points=15, segments=SEGMENTS, steps=None, **overrides):
    """A cached sweep of preset ``name``; ``overrides`` use ``__`` for the dot.

    ``steps`` defaults to STEPS, FINE_STEPS on the 48-segment mesh."""
    steps = steps or (FINE_STEPS if segments == FINE else STEPS)
    return _sweep(name, points, segments, steps,
                  tuple(sorted((k.replace("__", "."), v) for k, v in overrides.items())))


@pytest.fixture(autouse=True)
def _quiet_hertz_warnings():
    # 1R carbon reports "no Hertz ellipse" (NaN area) at high load: expected, see claim 1 notes
    logging.getLogger("woven_nlp").setLevel(logging.ERROR)
    yield
    logging.getLogger("woven_nlp").setLevel(logging.NOTSET)


def rel_change(a, b):
    """max |b/a − 1| over the loaded increments (row 0 is the rest state)."""
    return float(np.max(np.abs(b[1:] / a[1:] - 1.0)))


def straight_yarn_compliance(result):
    """S/EA of a whole warp [m/N] (paper Eq. 12, straight yarn: Δu_ex = P·S/EA)."""
    sc = result.scene
    ea = sc.warp.tensile_modulus_Pa * math.pi * sc.warp.diameter_m**2 / 4
    return sc.weave.weft_count * result.arc_lengths_m[0] / ea


# ---------------------------------------------------------------- claim 1
@pytest.mark.parametrize("name", GLASS + CARBON)
def test_claim1_contact_area_grows_fast_then_slowly(name):
    area = run(name)["contact_area_m2"]
    steps = np.diff(area)
    assert np.all(steps > 0)              # grows with the load
    assert np.all(np.diff(steps) < 0)     # concave on the uniform load grid: fast, then slower


# ---------------------------------------------------------------- claim 2
@pytest.mark.parametrize("case", [0, 1], ids=["case1", "case2"])
def test_claim2_glass_has_larger_area_and_reaction_than_carbon(case):
    glass, carbon = run(GLASS[case]), run(CARBON[case])
    assert np.array_equal(glass["load_warp_N"], carbon["load_warp_N"])  # equal loads
    assert np.all(glass["reaction_N"] > carbon["reaction_N"])
    assert np.all(glass["contact_area_m2"] > carbon["contact_area_m2"])
    assert np.all(run(GLASS[case], 1)["reaction_N"] > run(CARBON[case], 1)["reaction_N"])


def test_claim2_the_larger_reaction_comes_from_bending_stiffness():
    """The paper credits glass's 'greater tensile stiffness'; glass has the smaller E_L.

    At rest the interlacing force is held by bending: a half-wave of span s
    lifted by the two diameters under the crossing shear gives the beam
    estimate N ∝ B·(D_wa + D_we)/s³, so N_glass/N_carbon ≈ (B·D)_glass/(B·D)_carbon.
    """
    glass, carbon = run("glass-case1"), run("carbon-case1")
    g, c = glass.scene.warp, carbon.scene.warp
    beam = (g.bending_stiffness_Nm2 * g.diameter_m) / (c.bending_stiffness_Nm2 * c.diameter_m)
    # 5 %: the linear beam estimate leaves out the O(θ²) (~ crimp, 10 %) geometric terms,
    # which nearly cancel in the ratio of two fabrics of the same weave geometry
    assert glass["reaction_N"][0] / carbon["reaction_N"][0] == pytest.approx(beam, rel=0.05)
    assert g.tensile_modulus_Pa < c.tensile_modulus_Pa  # not the tensile stiffness
    # swapping in carbon's E_L leaves glass's reaction where it was; carbon's B halves it
    stiff = run("glass-case1", warp__tensile_modulus_Pa=c.tensile_modulus_Pa,
                weft__tensile_modulus_Pa=c.tensile_modulus_Pa)
    soft = run("glass-case1", warp__bending_stiffness_Nm2=c.bending_stiffness_Nm2,
               weft__bending_stiffness_Nm2=c.bending_stiffness_Nm2)
    change_e = rel_change(glass["reaction_N"], stiff["reaction_N"])
    change_b = rel_change(glass["reaction_N"], soft["reaction_N"])
    assert change_b > 3 * change_e


# ---------------------------------------------------------------- claim 3
@pytest.mark.parametrize("family", ["glass", "carbon"])
@pytest.mark.parametrize("points", [1, 15])
def test_claim3_kawabata_constants_barely_change_reaction_and_area(family, points):
    """Only K changed (case 1 → case 2's K, E_T and ν held): reaction and area stay put.

    Threshold 2C/D: the compression d ∈ [0, C) moves the centre lines by at
    most C = 0.3 µm, against an undulation of amplitude ~D/2, so any relative
    change it causes is of order C/(D/2) ≈ 1e-3.
    """
    name, other = FAMILIES[family]
    k = woven_nlp.presets.get(other).warp.kawabata_K_m_per_N
    base = run(name, points)
    changed = run(name, points, warp__kawabata_K_m_per_N=k, weft__kawabata_K_m_per_N=k)
    sc = base.scene.warp
    threshold = 2 * sc.kawabata_C_m / sc.diameter_m
    assert rel_change(base["reaction_N"], changed["reaction_N"]) < threshold
    if points == 15:  # with 1R the reported area is NaN at high load (no Hertz ellipse)
        assert rel_change(base["contact_area_m2"], changed["contact_area_m2"]) < threshold


@pytest.mark.parametrize("family", ["glass", "carbon"])
def test_claim3_table1_cases_change_the_area_through_hertz_not_kawabata(family):
    """The paper's two cases also change E_T and ν (Table 1): the area moves by ~30 %.

    Hertz at fixed curvatures: a, b ∝ (N(k_wa + k_we))^(1/3), k = (1 − ν²)/(πE_T),
    so area_2/area_1 ≈ (k₂N₂ / k₁N₁)^(2/3). The reaction changes less than the
    contact model (1R → 15R) changes it.
    """
    case1, case2 = (run(n) for n in FAMILIES[family])
    punctual = run(FAMILIES[family][0], 1)

    def k(y):
        return (1 - y.poisson_ratio**2) / (math.pi * y.transverse_modulus_Pa)
    s1, s2 = case1.scene, case2.scene
    n1, n2 = case1["reaction_N"], case2["reaction_N"]
    hertz = ((k(s2.warp) + k(s2.weft)) * n2 / ((k(s1.warp) + k(s1.weft)) * n1)) ** (2 / 3)
    measured = case2["contact_area_m2"] / case1["contact_area_m2"]
    assert np.all(np.abs(measured - 1) > 0.2)  # not "barely": the claim fails for the area
    # 10 %: the patch-mean crimp curvature (part of A + B) changes with a itself
    assert measured == pytest.approx(hertz, rel=0.10)
    dn_cases = np.abs(n2 - n1)[1:]
    dn_contact = np.abs(n1 - punctual["reaction_N"])[1:]
    assert np.all(dn_cases < dn_contact)


# ---------------------------------------------------------------- claim 4
@pytest.mark.parametrize("name", ["glass-case1", "carbon-case1"])
@pytest.mark.parametrize("points", [1, 15])
def test_claim4_extensional_displacement_nearly_linear_in_load(name, points):
    """Δu_ex = Σ(ℓ − ℓ⁰) cos θ: linear within 1 % of its range, slope rising to S/EA.

    The tangent slope is not constant: as the yarn straightens, cos θ → 1 and
    the slope rises from ≈ X⁰/EA towards S/EA (the geometric nonlinearity).
    """
    r = run(name, points)
    p, ext = r["load_warp_N"], r["du_warp_ext_m"]
    fit = np.polyval(np.polyfit(p, ext, 1), p)
    assert np.max(np.abs(fit - ext)) < 0.01 * (ext[-1] - ext[0])  # the 1 %
    slopes = np.diff(ext) / np.diff(p)
    assert np.all(np.diff(slopes) > 0)  # the compliance rises as cos θ → 1
    # at the last load the yarn is nearly straight: 1 − cos²θ ≈ 2 × its residual crimp c
    assert slopes[-1] == pytest.approx(straight_yarn_compliance(r), rel=2 * r["crimp_arc_warp"][-1])


@pytest.mark.parametrize("family", ["glass", "carbon"])
def test_claim4_extensional_displacement_insensitive_to_compression(family):
    """Between the Kawabata cases, and against rigid sections, Δu_ex moves by < 0.1 %."""
    case1, case2 = (run(n) for n in FAMILIES[family])
    rigid = run(FAMILIES[family][0], contact__compression=False)
    assert rel_change(case1["du_warp_ext_m"], case2["du_warp_ext_m"]) < 1e-3  # the 0.1 %
    assert rel_change(case1["du_warp_ext_m"], rigid["du_warp_ext_m"]) < 1e-3  # same 0.1 %


# ---------------------------------------------------------------- claim 5
@pytest.mark.parametrize("name", ["glass-case1", "carbon-case1"])
@pytest.mark.parametrize("points", [1, 15])
def test_claim5_flexural_displacement_is_j_shaped(name, points):
    """Δu_f(P) rises and flattens (P against Δu_f is a J): concave in P, compliance falls 10×."""
    r = run(name, points)
    slopes = np.diff(r["du_warp_flex_m"]) / np.diff(r["load_warp_N"])
    assert np.all(slopes > 0)
    assert np.all(np.diff(slopes) < 0)
    assert slopes[0] > 10 * slopes[-1]  # the J: easy uncrimping first, then locked


@pytest.mark.parametrize("name", ["glass-case1", "carbon-case1"])
def test_claim5_flexural_displacement_depends_little_on_contact_distribution(name):
    """1R and 15R differ, resolved by the mesh, but by less than 0.5 % (the paper: 'sensitive').

    Resolved: the 1R − 15R difference keeps its sign and changes by less than
    half its size from 24 to 48 segments (second-order mesh: the 24-segment
    error is ~4× the 48-segment one).
    """
    diffs = {}
    for seg in (SEGMENTS, FINE):
        d1, d15 = run(name, 1, seg)["du_warp_flex_m"], run(name, 15, seg)["du_warp_flex_m"]
        diffs[seg] = (d1 - d15)[1:]
        assert np.all(diffs[seg] > 0)                      # 1R uncrimps slightly more
        assert np.all(diffs[seg] < 5e-3 * d15[1:])          # but < 0.5 %: a line width on a plot
    # the 48-segment loads (every 4 N) are every second 24-segment load (every 2 N)
    coarse = diffs[SEGMENTS][STEPS // FINE_STEPS - 1::STEPS // FINE_STEPS]
    assert np.all(np.abs(diffs[FINE] - coarse) < 0.5 * diffs[FINE])


# ---------------------------------------------------------------- claim 6
@pytest.mark.parametrize("name", GLASS + CARBON)
def test_claim6_punctual_contact_is_not_stiffer_and_the_curves_approach(name):
    """Refuted in direction: 1R is (slightly) the softer one. The curves approach at high load.

    With 24 segments (the sign is mesh-resolved there: claim 5's check)
    Δu(1R) > Δu(15R) at every load, by < 0.5 %; the relative gap peaks inside
    the load range and is smaller at the last load.
    """
    one, fifteen = run(name, 1), run(name, 15)
    gap = (one["du_warp_m"] - fifteen["du_warp_m"])[1:] / fifteen["du_warp_m"][1:]
    assert np.all(gap > 0)
    assert np.all(gap < 5e-3)  # < 0.5 %: within a line width on the paper's plot
    assert gap[-1] < np.max(gap)


# ---------------------------------------------------------------- claim 7
@pytest.mark.parametrize("family", ["glass", "carbon"])
@pytest.mark.parametrize("points", [1, 15])
def test_claim7_smaller_k_gives_the_stiffer_compression(family, points):
    """Case 1 (smaller K) compresses less at every load, where the cases are resolvable.

    Glass is saturated from zero load on (K·N/L_c > 5, d > 0.99 C): its two
    curves differ by less than 1e-6 C beyond the first loads, below what the
    solver resolves; there the test only asserts the order up to that margin.
    """
    case1, case2 = (run(n, points) for n in FAMILIES[family])
    c = case1.scene.warp.kawabata_C_m
    d1, d2 = case1["compression_warp_m"], case2["compression_warp_m"]
    assert np.all(np.diff(d1) > -1e-9 * c) and np.all(np.diff(d2) > -1e-9 * c)  # grows with P
    resolvable = (c - d2) > 1e-6 * c  # the ξ = d/C resolution of the solve
    assert np.all(d1[resolvable] < d2[resolvable])
    assert np.all(d1 <= d2 + 1e-6 * c)
    if family == "glass":
        assert np.all(d1 > 0.99 * c) and np.all(d2 > 0.99 * c)
    else:
        assert np.all(resolvable)


# ---------------------------------------------------------------- claim 8
@pytest.mark.parametrize("name", ["glass-case1", "carbon-case1"])
@pytest.mark.parametrize("column", ["du_warp_m", "reaction_N", "contact_area_m2"])
def test_claim8_fifteen_contact_points_are_enough(name, column):
    """NR = 15 → 31 changes the response by < 0.5 %, less than the 12-segment mesh error,
    and the NR error shrinks at least 3× from 7 → 15 to 15 → 31 (strip quadrature of
    the Hertz pressure converges like 1/NR²: 4.3× expected)."""
    q = {nr: run(name, nr, FINE)[column][1:] for nr in (7, 15, 31)}
    coarse_mesh = run(name, 15, 12, steps=FINE_STEPS)[column][1:]
    change = np.abs(q[31] - q[15])
    assert np.all(change < 5e-3 * np.abs(q[31]))     # invisible on a figure
    assert np.all(change < np.abs(coarse_mesh - q[15]))
    assert np.all(np.abs(q[15] - q[7]) > 3 * change)


# ---------------------------------------------------------------- the script
def test_reproduce_paper_quick_writes_every_figure_and_csv(tmp_path):
    spec = importlib.util.spec_from_file_location("reproduce_paper", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    assert module.main(["--out", str(tmp_path), "--quick"]) == 0
    for k in range(1, 8):
        png = tmp_path / f"fig5_{k}.png"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000
        rows = list(csv.DictReader(open(tmp_path / f"fig5_{k}.csv")))
        assert len(read_strict(tmp_path / f"fig5_{k}.csv", allow_nan="*")) == len(rows)
        assert rows and all(math.isfinite(float(r["load_warp_N"])) for r in rows)
    pet = list(csv.DictReader(open(tmp_path / "fig5_7.csv")))
    width = woven_nlp.presets.get("pet").weave.warp_count  # 50 mm × 14 warps/cm
    assert width == 70
    for r in pet:
        assert float(r["force_sample_N"]) == pytest.approx(width * float(r["load_warp_N"]))
    assert max(float(r["elongation_percent"]) for r in pet) < 5  # the small-strain range
