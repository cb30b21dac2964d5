"""The biaxial response map (woven_nlp.export.biaxial): its points reach their target
strains, its uniaxial edges are the uniaxial sweeps of the same scene, and its loads
reproduce the strains in a sweep of their own, on another path from rest."""

from __future__ import annotations

import functools
import math

import numpy as np
import pytest

from woven_nlp import SceneError, sweep
from woven_nlp.scene import presets
from woven_nlp.export import biaxial_map
from woven_nlp.export.biaxial import _newton
from woven_nlp.export.response import Biaxial, exchanged, yarn_scale_N

#: a sweep to the same load on another path reaches the same equilibrium to the
#: solver's tolerance (1e-10 on the KKT residual); strains agree to well within this
SAME_STATE = 1e-8
STRAIN_TOL = 1e-10  # the map's Newton tolerance on the strains (the solver's)


THICKNESS_M = 1e-3
STRAIN_MAX = 0.04


def glass_scene():
    return presets.get("glass-case1").with_values({"contact.points": 1,
                                                 "discretization.segments_per_half_wave": 24})


@functools.lru_cache(maxsize=None)
def glass_map(grid: int):
    """The map of glass-case1 (NR = 1, 24 segments) to 4 %, t = 1 mm: computed once per
    session for every test file of the export."""
    return biaxial_map(glass_scene(), thickness_m=THICKNESS_M, strain_max=STRAIN_MAX, grid=grid)


@pytest.fixture(scope="module")
def scene():
    return glass_scene()


@pytest.fixture(scope="module")
def fabric_map():
    return glass_map(3)


def test_every_grid_point_reaches_its_target_strains(fabric_map):
    grid = [r for r in fabric_map.rows if r["point"] == "grid"]
    assert len(grid) == 9 and all(r["status"] in ("converged", "rest") for r in grid)
    for r in grid:
        target = fabric_map.strains[r["i"]], fabric_map.strains[r["j"]]
        assert abs(r["strain_warp"] - target[0]) <= STRAIN_TOL
        assert abs(r["strain_weft"] - target[1]) <= STRAIN_TOL
        if r["status"] == "converged":
            assert r["load_warp_N"] > 0 and r["load_weft_N"] > 0


def test_the_uniaxial_warp_edge_is_the_uniaxial_sweep_of_the_scene(scene, fabric_map):
    edge = fabric_map.edge("warp")
    assert len(edge) == 2
    loads = [r["load_warp_N"] for r in edge]
    uni = scene.with_values({"load.biaxial_ratio": 0.0})
    result = sweep(uni, loads=[0.0, 0.3 * loads[0], loads[0], 0.5 * (loads[0] + loads[1]),
                               loads[1]], progress=False)
    assert result.complete
    rows = [result.rows[2], result.rows[4]]
    for mine, theirs, target in zip(edge, rows, fabric_map.strains[1:]):
        assert mine["load_weft_N"] == 0.0
        assert abs(mine["strain_warp"] - target) <= STRAIN_TOL
        assert abs(mine["strain_warp"] - theirs["strain_warp"]) <= SAME_STATE
        assert abs(mine["strain_weft"] - theirs["strain_weft"]) <= SAME_STATE
        assert theirs["strain_weft"] < 0  # the crimp interchange: the unloaded weft shortens


def test_the_uniaxial_weft_edge_is_the_exchanged_scenes_warp_edge(scene, fabric_map):
    edge = fabric_map.edge("weft")
    swapped = exchanged(scene).with_values({"load.biaxial_ratio": 0.0})
    result = sweep(swapped, loads=[0.0] + [r["load_weft_N"] for r in edge], progress=False)
    for mine, theirs in zip(edge, result.rows[1:]):
        assert mine["load_warp_N"] == 0.0
        assert abs(mine["strain_weft"] - theirs["strain_warp"]) <= SAME_STATE
        assert abs(mine["strain_warp"] - theirs["strain_weft"]) <= SAME_STATE


def test_exchanged_swaps_the_families():
    sc = presets.get("glass-case1").with_values({"weft.tensile_modulus_Pa": 2.5e9,
                                                 "weave.weft_spacing_m": 1.5e-3,
                                                 "weave.weft_count": 12})
    sw = exchanged(sc)
    assert sw.warp == sc.weft and sw.weft == sc.warp
    assert (sw.weave.warp_spacing_m, sw.weave.weft_spacing_m) == (1.5e-3, 1.375e-3)
    assert (sw.weave.warp_count, sw.weave.weft_count) == (12, 16)
    assert exchanged(sw) == sc


@pytest.mark.conformance("export", "unit cell")
def test_a_biaxial_point_is_the_sweep_of_its_own_ray(scene, fabric_map):
    """The map's loads, swept from rest on their ray in other steps, give its strains."""
    r = next(r for r in fabric_map.rows if (r["i"], r["j"]) == (2, 1) and r["point"] == "grid"
             if "i" in r)
    ray = scene.with_values({"load.biaxial_ratio": r["load_weft_N"] / r["load_warp_N"]})
    res = sweep(ray, loads=list(np.linspace(0.0, r["load_warp_N"], 8)), progress=False)
    assert abs(res.rows[-1]["strain_warp"] - r["strain_warp"]) <= SAME_STATE
    assert abs(res.rows[-1]["strain_weft"] - r["strain_weft"]) <= SAME_STATE


def test_forces_per_width_and_stresses_follow_the_spacings_and_thickness(scene, fabric_map):
    for r in fabric_map.rows:
        if r["status"] != "converged":
            continue
        assert r["force_warp_N_per_m"] == pytest.approx(r["load_warp_N"] / 1.375e-3, rel=1e-15)
        assert r["stress_weft_Pa"] == pytest.approx(r["load_weft_N"] / 1.375e-3 / THICKNESS_M,
                                                    rel=1e-15)


def test_a_point_beyond_the_uniaxial_edge_is_a_compression_row_not_a_solution(scene, fabric_map):
    """Under a warp strain of 4 % the weft shortens by more than 4 % with no weft load
    (the uniaxial edge): holding it at -1 % more would need a weft compression."""
    edge = fabric_map.edge("warp")[-1]
    target = np.array([edge["strain_warp"], edge["strain_weft"] - 0.01])
    bi = Biaxial(scene, 3, 1e-10)
    ev, jac = bi.jacobian(np.array([edge["load_warp_N"], 0.05]))
    found, _, status = _newton(bi, target, ev.loads_N, jac, STRAIN_TOL, yarn_scale_N(scene))
    assert found is None and status == "compression: the weft would need a negative load"


@pytest.mark.parametrize("kwargs, field", [
    ({"thickness_m": 0.0}, "--thickness-m"), ({"thickness_m": -1e-3}, "--thickness-m"),
    ({"thickness_m": math.nan}, "--thickness-m"), ({"strain_max": 0.0}, "--strain-max"),
    ({"strain_max": 1.5}, "--strain-max"), ({"grid": 1}, "--grid"), ({"grid": 2.5}, "--grid")])
def test_bad_arguments_are_named(scene, kwargs, field):
    args = {"thickness_m": 1e-3, "strain_max": 0.05, "grid": 3} | kwargs
    with pytest.raises(SceneError, match=field):
        biaxial_map(scene, **args)


@pytest.mark.parametrize("kwargs, word", [({"steps": 0}, "steps"), ({"steps": 1.5}, "steps"),
                                          ({"strain_tol": 0.0}, "strain_tol")])
def test_bad_solver_arguments_are_named(scene, kwargs, word):
    with pytest.raises(ValueError, match=word):
        biaxial_map(scene, 1e-3, **kwargs)


def test_a_patch_only_scene_is_refused_before_any_build():
    sc = presets.get("glass-case1").with_values({"weave.pattern": "twill-2/2"})
    with pytest.raises(SceneError, match="plain weave"):
        biaxial_map(sc, 1e-3)


def test_the_weft_edge_of_an_unlike_fabric_is_the_limit_of_a_vanishing_warp_load():
    """Warp and weft unlike (weft stiffer, wider spaced): the weft edge, solved on the
    exchanged scene, agrees with the biaxial state of the same weft load and a warp load
    a millionth of it, solved on the scene itself (strains continuous in the loads)."""
    sc = presets.get("glass-case1").with_values({
        "contact.points": 1, "discretization.segments_per_half_wave": 24,
        "weft.tensile_modulus_Pa": 2.6e9, "weft.bending_stiffness_Nm2": 0.45e-6,
        "weave.weft_spacing_m": 1.5e-3})
    fabric = biaxial_map(sc, 1e-3, strain_max=0.03, grid=2)
    edge = fabric.edge("weft")[0]
    assert abs(edge["strain_weft"] - 0.03) <= STRAIN_TOL and edge["strain_warp"] < 0
    p_we = edge["load_weft_N"]
    near = Biaxial(sc, 3, 1e-10).evaluate([1e-6 * p_we, p_we])[0]
    # dε/dP_wa·P_wa with P_wa = 1e-6·P_we: of order 1e-6 of the strains
    assert abs(near.strains[1] - edge["strain_weft"]) <= 1e-6
    assert abs(near.strains[0] - edge["strain_warp"]) <= 1e-6
    assert abs(edge["strain_warp"] - fabric.edge("warp")[0]["strain_weft"]) > 1e-3  # unlike


class _Linear:
    """ε = A·P, no equilibrium above a warp load (a stand-in for the fabric's sweeps)."""

    A = np.array([[0.004, -0.003], [-0.002, 0.005]])

    def __init__(self, limit_N):
        self.limit_N, self.calls = limit_N, 0

    def evaluate(self, loads):
        from woven_nlp.export.response import Evaluation, Unreached

        self.calls += 1
        loads = np.asarray(loads, float)
        if loads[0] > self.limit_N:
            raise Unreached(f"no converged equilibrium at P_warp = {loads[0]:g} N")
        return Evaluation(loads, self.A @ loads, {}), None, None

    def jacobian(self, loads):
        return self.evaluate(loads)[0], self.A.copy()


def test_newton_halves_back_from_a_load_without_equilibrium_and_names_compression():
    target = np.array([0.01, 0.02])
    exact = np.linalg.solve(_Linear.A, target)
    model = _Linear(limit_N=1.2 * exact[0])
    ev, _, status = _newton(model, target, 4.0 * exact, None, 1e-12, 1.0, anchor=0.5 * exact)
    assert status == "converged" and np.allclose(ev.loads_N, exact, rtol=1e-12)
    # without a solved state to return to, the first failure is the point's status
    ev, _, status = _newton(_Linear(0.0), target, exact, None, 1e-12, 1.0)
    assert ev is None and status.startswith("unreached: no converged equilibrium")
    # a target that needs a negative weft load: the weft load falls to the floor
    ev, _, status = _newton(_Linear(1e9), np.array([0.02, -0.02]), np.array([1.0, 1.0]), None,
                            1e-12, 1.0)
    assert np.linalg.solve(_Linear.A, [0.02, -0.02])[1] < 0
    assert ev is None and status == "compression: the weft would need a negative load"
