"""A long periodic yarn's second derivatives from a short yarn's regions
(woven_nlp.model.yarn_tiles) against the whole yarn differentiated (woven_nlp.model.yarn_newton)."""

import casadi as ca
import numpy as np
import pytest

from woven_nlp.scene import presets
from woven_nlp.model import yarn_newton
from woven_nlp.loading.loadpath import build_problem, sweep
from woven_nlp.model.yarn_layout import half_wave_layout, yarn_layout
from woven_nlp.model.yarn_tiles import (INTERIOR, SEAM, SHORT_CROSSINGS, Entries, _reads_near,
    repeat_spacing, tiled_function)

LENGTH_UNIT_M = 1e-3
SECOND = ("e", "H", "Hc", "Eb", "Ec")


def _arguments(layout, mean_rows, seed):
    """Inputs (b, c, S, EA, B, P) of a yarn near a woven state: small angles, semi-axes
    well inside half a half-wave."""
    rng = np.random.default_rng(seed)
    m, n = layout.size, layout.crossings
    arc = rng.uniform(2.0e-3, 2.2e-3, layout.piece_count)
    c = np.concatenate([rng.uniform(0.05, 0.2, n) * arc.mean(), rng.uniform(-1, 1, 2 * n),
                        rng.uniform(-1, 1, mean_rows), rng.uniform(-0.1, 0.1, n)])
    return [rng.uniform(-0.3, 0.3, 2 * m) * np.r_[np.ones(m), 1e-3 * np.ones(m)], c, arc,
            1.5e3, 7e-7, 4.0]


def _whole(layout, mean_rows, names):
    sym = yarn_newton.YarnSymbols(layout.key, LENGTH_UNIT_M, mean_rows)
    return ca.Function("whole", sym.inputs, [sym.expression(k) for k in names])


@pytest.mark.parametrize("crossings, segments, points, mean_rows", [
    (5, 8, 1, 1), (6, 7, 3, 1), (8, 10, 4, 0), (9, 12, 2, 1), (8, 96, 15, 1)])
def test_tiled_second_derivatives_equal_the_whole_yarns(crossings, segments, points,
                                                         mean_rows):
    layout = yarn_layout(crossings, segments, points, True)
    q = repeat_spacing(layout)
    assert q == layout.size // crossings
    short = yarn_newton.YarnSymbols((SHORT_CROSSINGS, segments, points, True, "yarn"),
                                    LENGTH_UNIT_M, mean_rows)
    tiled = tiled_function(short.inputs, {k: short.expression(k) for k in SECOND},
                           crossings, q, yarn_newton._vectors(mean_rows), yarn_newton.AXES,
                           SECOND, ["b", "c", "S", "EA", "B", "P"])
    assert tiled is not None
    whole = _whole(layout, mean_rows, SECOND)
    for seed in (0, 1):
        args = _arguments(layout, mean_rows, seed)
        for name, x, y in zip(SECOND, tiled.call(args), whole.call(args)):
            assert x.sparsity() == y.sparsity(), name
            x, y = np.array(x.nonzeros()), np.array(y.nonzeros())
            assert np.all(np.isfinite(y)), name
            assert np.max(np.abs(x - y)) <= 1e-14 * np.max(np.abs(y)), name


def test_only_periodic_repeats_of_more_than_the_short_yarn_are_tiled():
    assert repeat_spacing(yarn_layout(SHORT_CROSSINGS + 1, 8, 3, True)) is not None
    assert repeat_spacing(yarn_layout(SHORT_CROSSINGS, 8, 3, True)) is None
    assert repeat_spacing(yarn_layout(9, 8, 3, False)) is None  # a finite yarn's ends
    assert repeat_spacing(half_wave_layout(8, 3)) is None


def test_a_template_reading_two_regions_away_or_across_the_seam_is_refused():
    q, n = 10, SHORT_CROSSINGS
    entries = Entries([("node", None)], n, q)
    b = ca.SX.sym("b", entries.size)
    c, s = ca.SX.sym("c", 0), ca.SX.sym("S", 0)

    def reads(*nodes):
        return ca.Function("t", [b, c, s], [ca.sum1(ca.vertcat(*[b[i] ** 2 for i in nodes]))])

    empty = [Entries([], n, q)] * 2
    centre = INTERIOR * q
    assert _reads_near(reads(centre - 3, centre + 4), [entries, *empty], INTERIOR)
    assert _reads_near(reads(centre - q, centre + q - 1), [entries, *empty], INTERIOR)
    # a node of region 0 (two regions from region 2)
    assert not _reads_near(reads(centre, 0), [entries, *empty], INTERIOR)
    # within the neighbouring region, but farther back than a region's nodes: a region
    # next to the seam would read across it
    assert not _reads_near(reads(centre - q - 2), [entries, *empty], INTERIOR)
    # the seam's own template reads across it, as the long yarn's region 0 does
    assert _reads_near(reads(n * q - 3, 2), [entries, *empty], SEAM)


@pytest.mark.parametrize("preset, values, tiled_families", [
    ("glass-case1", {"weave.warp_count": 10, "weave.weft_count": 8, "contact.points": 3,
                     "domain.kind": "periodic-patch"}, 2),  # a warp's 8 crossings, a weft's 10
    # (one layout; uneven loads: the whole patch, not one repeat of it)
    ("twill-2-2", {"weave.warp_count": 8, "weave.weft_count": 8,
                   "load.warp_factors": [1.0, 1.1] * 4}, 1)])
def test_a_long_patch_sweeps_the_same_with_whole_and_tiled_second_derivatives(
        monkeypatch, preset, values, tiled_families):
    scene = presets.get(preset).with_values({
        **values, "discretization.segments_per_half_wave": 12, "load.steps": 3})
    made = []

    def spied(*args):
        made.append(tiled_function(*args))
        return made[-1]

    yarn_newton._yarn_newton.cache_clear()
    monkeypatch.setattr(yarn_newton, "tiled_function", spied)
    tiled = sweep(scene, problem=build_problem(scene), progress=False)
    assert len(made) == tiled_families and None not in made
    yarn_newton._yarn_newton.cache_clear()
    monkeypatch.setattr(yarn_newton, "TILED_CROSSINGS", 10**6)
    whole_problem = build_problem(scene)
    yarn_newton._yarn_newton.cache_clear()  # (no tiled Function left for later tests)
    whole = sweep(scene, problem=whole_problem, progress=False)
    assert tiled.complete and whole.complete
    assert all(s.solution.status == "joint Newton" for s in tiled.states)
    for column in ("du_warp_m", "du_weft_m", "reaction_N", "contact_a_m", "energy_bending_J"):
        a, b = tiled[column], whole[column]
        assert np.max(np.abs(a - b)) <= 1e-12 * np.max(np.abs(b)), column
