"""One contract under every verb and every scene: a built problem serves every scene of
its topology on every domain, with the rows of a fresh build; a scene of another
topology is refused, naming the key; a study gives every variant the numbers of a
direct sweep of that variant, whatever the domain.

Every scene has unequal warp and weft spacings and unequal warp and weft yarns, so
that a swapped index cannot hide; the references are independent fresh builds.
"""

import numpy as np
import pytest

from glass_scenes import glass
from woven_nlp.loading.loadpath import build_problem, sweep
from woven_nlp.solve.problem_contract import SolveProblem
from woven_nlp.results.sweep_result import COLUMNS, TIMING_COLUMNS
from woven_nlp.scene.schema import SceneError
from woven_nlp.derivatives.sensitivities import sensitivity
from woven_nlp.study import loads_study, run_study
from woven_nlp.study import variants as study_variants
from woven_nlp.study.table import StudyTable
from woven_nlp.study.worker import clear_cache
from woven_nlp.solve.topology import run_time_keys, topology_key, domain_of

KEPT = [c for c in COLUMNS if c not in TIMING_COLUMNS]
#: unequal spacings and yarns in every scene
BASE = {"load.steps": 3, "weave.warp_spacing_m": 1.3e-3, "weft.bending_stiffness_Nm2": 3.0e-7,
        "weft.tensile_modulus_Pa": 1.5e9}
#: every kind of scene of the conformance matrix, with its expected domain
KINDS = {
    "unit-cell": ({}, "unit-cell"),
    "periodic patch": ({"weave.warp_count": 4, "weave.weft_count": 2,
                        "domain.kind": "periodic-patch"}, "periodic-patch"),
    "per-yarn loads": ({"weave.warp_count": 4, "weave.weft_count": 2,
                        "load.warp_factors": [1.0, 1.2, 0.9, 1.0]}, "periodic-patch"),
    "finite patch": ({"weave.warp_count": 4, "weave.weft_count": 4,
                      "domain.kind": "finite-patch"}, "finite-patch"),
    "twill 2/1": ({"weave.pattern": "twill-2/1", "weave.warp_count": 3,
                   "weave.weft_count": 3}, "repeat"),
    "basket 2/2": ({"weave.pattern": "basket-2/2", "weave.warp_count": 4,
                    "weave.weft_count": 4}, "repeat"),
    "satin 5": ({"weave.pattern": "satin-5", "weave.warp_count": 5,
                 "weave.weft_count": 5}, "repeat"),
}


def scene_of(kind, **values):
    return glass(1, **BASE, **KINDS[kind][0], **values)


def run_time_variant(scene) -> dict:
    """New values of every key the scene's domain reads at solve time (topology
    docstring), all at once: if the built problem had baked any of them in, the rebound
    problem's rows would differ from a fresh build's."""
    domain = domain_of(scene)
    w = scene.weave
    new = {"name": "variant", "load.warp_max_N": 8.0, "load.steps": 4,
           "weave.warp_spacing_m": 1.45e-3}
    for i, table in enumerate(("warp", "weft")):
        yarn = getattr(scene, table)
        factor = (1.15, 0.9)[i]
        for k in ("diameter_m", "tensile_modulus_Pa", "bending_stiffness_Nm2", "kawabata_C_m",
                  "kawabata_K_m_per_N"):
            new[f"{table}.{k}"] = getattr(yarn, k) * factor
    new["warp.transverse_modulus_Pa"] = scene.warp.transverse_modulus_Pa * 1.2
    new["weft.poisson_ratio"] = scene.weft.poisson_ratio * 0.8
    if domain == "unit-cell":
        new["weave.weft_spacing_m"] = 1.42e-3
    if scene.load.warp_factors is not None:
        new["load.warp_factors"] = [1.0, 0.8, 1.1, 1.3]
    if domain in ("unit-cell", "repeat"):
        new["weave.warp_count"] = 2 * w.warp_count
    assert set(new) <= set(run_time_keys(domain)) | {"name"}
    return new


def _rows(result):
    return [[r[c] for c in KEPT] for r in result.rows]


@pytest.fixture(scope="module", params=list(KINDS))
def built(request):
    scene = scene_of(request.param)
    assert domain_of(scene) == KINDS[request.param][1]
    problem = build_problem(scene)
    return request.param, scene, problem, sweep(scene, problem=problem)


def test_every_problem_is_of_the_contract(built):
    _, scene, problem, _ = built
    assert isinstance(problem, SolveProblem)
    assert problem.full_scene == scene and problem.topology == topology_key(scene)


def test_a_rebound_problem_equals_a_fresh_build_bit_for_bit(built):
    kind, scene, problem, first = built
    variant = scene.with_values(run_time_variant(scene))
    assert topology_key(variant) == topology_key(scene)
    reused = sweep(variant, problem=problem)  # sweep points the problem at the variant
    fresh = sweep(variant)
    assert reused.complete and fresh.complete
    assert _rows(reused) == _rows(fresh)  # the same floats
    assert _rows(reused) != _rows(first)  # the variant did change the result
    assert _rows(sweep(scene, problem=problem)) == _rows(first)  # and back


@pytest.mark.parametrize("kind, values, named", [
    ("unit-cell", {"contact.compression": False}, "contact.compression"),
    ("unit-cell", {"contact.points": 2}, "contact.points"),
    ("per-yarn loads", {"weave.weft_spacing_m": 1.4e-3}, "weave.weft_spacing_m"),
    ("twill 2/1", {"weave.pattern": "twill-1/2"}, "weave.pattern"),
    ("per-yarn loads", {"weave.weft_count": 4}, "weave.weft_count"),
    ("finite patch", {"domain.kind": "periodic-patch", "load.warp_factors": [1, 1, 1, 1.1]},
     "domain"),
])
def test_a_problem_of_another_topology_is_refused_naming_the_key(kind, values, named):
    scene = scene_of(kind)
    problem = build_problem(scene)
    other = scene.with_values(values)
    with pytest.raises(SceneError, match=f"another topology.*{named}"):
        sweep(other, problem=problem)
    with pytest.raises(SceneError, match=f"another topology.*{named}"):
        sensitivity(other, ["warp.bending_stiffness_Nm2"], ["strain_warp"], problem=problem)


@pytest.mark.conformance("sweep", "2/1 twill", "2/2 basket", "5-harness satin")
@pytest.mark.parametrize("kind", ["twill 2/1", "basket 2/2", "satin 5"])
def test_one_repeat_of_a_weave_equals_the_patch_of_every_yarn(kind):
    """The sweep of a weave by two domains: its repeat for the scene (results scaled to the
    whole scene's yarns) and the periodic patch of all the scene's yarns, twice the repeat
    along the warps (two NLPs of one equilibrium at KKT tolerance 1e-10)."""
    scene = scene_of(kind)
    w = scene.weave
    scene = scene.with_values({"weave.weft_count": 2 * w.weft_count})
    whole = scene.with_values({"domain.kind": "periodic-patch"})
    assert domain_of(scene) == "repeat" and domain_of(whole) == "periodic-patch"
    a, b = sweep(scene), sweep(whole)
    assert a.complete and b.complete
    for c in ("du_warp_m", "du_weft_m", "reaction_N", "contact_a_m", "crimp_warp", "crimp_weft",
              "energy_bending_J", "work_external_J", "strain_warp", "strain_weft"):
        scale = max(np.max(np.abs(b[c])), 1e-300)
        assert np.max(np.abs(a[c] - b[c])) <= 1e-8 * scale, c


def test_a_scene_of_another_modulus_and_spacing_is_answered_for_itself():
    """The issue's case: glass-case1's problem swept with a scene of another modulus and
    warp spacing answers for that scene, not for the one it was built for."""
    scene = glass(1)
    problem = build_problem(scene)
    other = scene.with_values({"warp.tensile_modulus_Pa": 2.2e9, "weave.warp_spacing_m": 1.5e-3})
    assert _rows(sweep(other, problem=problem)) == _rows(sweep(other))


STUDY = """
[study]
scene = "scene.toml"
method = "grid"
chunk = 1

[vary]
"warp.tensile_modulus_Pa" = { values = MODULI }
"weave.warp_spacing_m" = { values = [1.3e-3, 1.5e-3] }

[outputs]
columns = ["du_warp_m", "reaction_N", "strain_weft"]
at_load_N = [20.0]
"""


def _study(scene, folder, moduli=(1.0e9, 4.0e9)):
    scene.write(folder / "scene.toml")
    return loads_study(STUDY.replace("MODULI", repr(list(moduli))), folder=folder)


def _check_against_direct_sweeps(study, run):
    table = StudyTable.read(run.out / "study.csv")
    assert len(table.rows) == len(study_variants(study)) and set(table["status"]) == {"ok"}
    values = {c: table[c] for c in table.header if c not in ("status", "reason", "validity")}
    for i in range(len(table.rows)):
        scene = study.scene.with_values({k: float(values[k][i]) for k in
                                         ("warp.tensile_modulus_Pa", "weave.warp_spacing_m")})
        direct = sweep(scene)
        for c in ("du_warp_m", "reaction_N", "strain_weft"):
            assert values[f"{c}@20N"][i] == pytest.approx(direct[c][-1], rel=1e-9, abs=0.0), c


@pytest.mark.conformance("study", "unit cell", "periodic patch", "per-yarn loads", "finite patch", "2/1 twill", "2/2 basket", "5-harness satin")
@pytest.mark.parametrize("kind", list(KINDS))
def test_a_study_equals_direct_sweeps_of_its_variants(kind, tmp_path):
    study = _study(scene_of(kind), tmp_path)
    clear_cache()
    run = run_study(study, tmp_path / "out", workers=1)
    assert sum(run.builds.values()) == 1  # one topology: one build, three rebinds
    _check_against_direct_sweeps(study, run)


@pytest.mark.conformance("study", "2/2 twill")
def test_a_twill_study_on_two_processes_equals_direct_sweeps(tmp_path):
    """The issue's case (a 2/2 twill, the tensile modulus varied), on a process pool of two
    workers, each reusing its problem."""
    scene = glass(1, **BASE, **{"weave.pattern": "twill-2/2", "weave.warp_count": 4,
                                "weave.weft_count": 4})
    study = _study(scene, tmp_path, moduli=(1.0e9, 1.9e9, 4.0e9))
    run = run_study(study, tmp_path / "out", workers=2)
    assert max(run.builds.values()) == 1 and sum(run.builds.values()) <= 2
    _check_against_direct_sweeps(study, run)


def test_a_problem_with_the_weft_load_term_serves_a_uniaxial_scene_but_not_back():
    """α = 0 leaves the weft load term out of the unit cell: a problem built without it
    cannot serve α ≠ 0, while one built with it serves α = 0 (the term times P_we = 0)."""
    uniaxial = glass(1, **BASE)
    biaxial = uniaxial.with_values({"load.biaxial_ratio": 0.5})
    with pytest.raises(SceneError, match="load.biaxial_ratio"):
        sweep(biaxial, problem=build_problem(uniaxial))
    served, fresh = sweep(uniaxial, problem=build_problem(biaxial)), sweep(uniaxial)
    for c in ("du_warp_m", "du_weft_m", "reaction_N", "strain_weft", "energy_bending_J"):
        assert np.allclose(served[c], fresh[c], rtol=1e-9, atol=0.0), c
