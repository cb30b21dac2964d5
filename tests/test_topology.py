"""One built problem serves every variant of its topology, bit for bit.

The reference is an independent fresh build per variant: a reused problem that
kept anything of the scene it was built for (a constant of p, the rest arc
lengths, a cached rest-length midpoint) would give other rows.
"""

import pytest

from glass_scenes import glass
from woven_nlp.loading.loadpath import build_problem, sweep
from woven_nlp.results.sweep_result import COLUMNS, TIMING_COLUMNS
from woven_nlp.solve.topology import topology_key

KEPT = [c for c in COLUMNS if c not in TIMING_COLUMNS]

#: values read at solve time only: NLP parameters, the load path, the spacings, counts
VARIANTS = [
    {"warp.bending_stiffness_Nm2": 2.5e-7, "weft.tensile_modulus_Pa": 2.2e9},
    {"weave.warp_spacing_m": 1.5e-3, "warp.diameter_m": 0.6e-3, "load.warp_max_N": 12.0},
    {"weave.weft_spacing_m": 1.25e-3, "weave.warp_spacing_m": 1.45e-3},
    {"warp.transverse_modulus_Pa": 2e9, "weft.poisson_ratio": 0.3},
    {"warp.kawabata_K_m_per_N": 4e-3, "weft.kawabata_C_m": 0.5e-6, "load.steps": 3,
     "weave.weft_count": 8},
]


def _rows(result):
    return [[r[c] for c in KEPT] for r in result.rows]


@pytest.mark.parametrize("points", [1, 3])
def test_reused_problem_equals_fresh_build_bit_for_bit(points):
    base = glass(points)
    problem = build_problem(base)
    first = sweep(base, problem=problem)
    for values in VARIANTS:
        variant = base.with_values(values)
        assert topology_key(variant) == topology_key(base)
        problem.rebind(variant)
        reused = sweep(variant, problem=problem)
        fresh = sweep(variant)
        assert reused.complete and fresh.complete
        assert _rows(reused) == _rows(fresh)  # exact equality: same floats, same order
        assert list(reused.arc_lengths_m) == list(fresh.arc_lengths_m)
        assert _rows(reused) != _rows(first)  # the variant did change the result
    problem.rebind(base)
    assert _rows(sweep(base, problem=problem)) == _rows(first)


@pytest.mark.parametrize("values", [
    {"contact.points": 2}, {"discretization.segments_per_half_wave": 14},
    {"contact.compression": False}, {"load.biaxial_ratio": 0.5},
])
def test_baked_values_change_the_topology(values):
    base = glass(1)
    variant = base.with_values(values)
    assert topology_key(variant) != topology_key(base)
    with pytest.raises(ValueError, match="another topology"):
        build_problem(base).rebind(variant)


def test_nonzero_biaxial_ratios_share_a_topology():
    base = glass(1, **{"load.biaxial_ratio": 0.5})
    variant = base.with_values({"load.biaxial_ratio": 0.25})
    assert topology_key(base) == topology_key(variant)
    problem = build_problem(base)
    sweep(base, problem=problem)
    problem.rebind(variant)
    assert _rows(sweep(variant, problem=problem)) == _rows(sweep(variant))
