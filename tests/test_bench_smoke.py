"""The speed-against-error benchmark runs in its smoke mode and measures what it says.

The smoke mode (a 4-increment path, segments 4 and 8, NR 1 and 3) must write
its CSV and figure; its error column must fall at the discretisation's
second order (doubling the segments divides the error by about 4), which a
broken error measure or a reference from the wrong model would not give.
The scipy baseline runs only where scipy is importable (a benchmark extra).
The Pareto front is checked on a ladder whose front is worked out by hand, and
the default discretisation against the issue's accuracy criterion (the coarsest
ladder level within 1e-4 of the reference); its place on the time axis is a
measurement (docs/benchmarks.md), not a test.
"""

import csv
import importlib
import importlib.util
import sys
from pathlib import Path

import pytest

from woven_nlp.scene import presets
from woven_nlp.loading.loadpath import sweep

from strict_csv import read_strict

SCRIPTS = Path(__file__).resolve().parent.parent / "scripts"


def _script(name):
    """A module of scripts/ (not a package), imported by name."""
    sys.path.insert(0, str(SCRIPTS))
    try:
        return importlib.import_module(name)
    finally:
        sys.path.remove(str(SCRIPTS))


@pytest.fixture(scope="module")
def smoke(tmp_path_factory):
    bench = _script("bench_speed_vs_error")
    out = tmp_path_factory.mktemp("bench")
    args = ["--smoke", "--out", str(out)]
    if importlib.util.find_spec("scipy") is None:
        args.append("--no-baseline")
    rows, baseline = bench.main(args)
    return out, rows, baseline


def test_smoke_writes_csv_and_figure(smoke):
    out, rows, _ = smoke
    with (out / "speed_vs_error.csv").open() as fh:
        table = list(csv.DictReader(fh))
    assert (out / "speed_vs_error.png").stat().st_size > 0
    assert len(table) >= len(rows)
    assert any(r["pareto"] == "1" for r in table)
    # every numeric cell a plain number; a configuration that was not run has nan times
    strict = read_strict(out / "speed_vs_error.csv", allow_nan="*")
    assert len(strict) == len(table)


@pytest.mark.parametrize("points", [1, 3])
def test_smoke_error_falls_at_second_order(smoke, points):
    _, rows, _ = smoke
    err = {r["config"].segments: r["error_du"] for r in rows
           if r["config"].label.startswith("segments=") and r["config"].points == points}
    # midpoint-rule chain: error ∝ h², measured against a 16-segment reference, so the
    # 4 → 8 ratio is (1/16 − 1/256)/(1/64 − 1/256) = 5 in the asymptotic range; 3–8
    # allows for the coarse meshes not being asymptotic yet
    assert 3.0 < err[4] / err[8] < 8.0


@pytest.mark.skipif(importlib.util.find_spec("scipy") is None, reason="scipy (bench extra) absent")
def test_smoke_baseline_agrees_with_woven_nlp_on_the_same_discretisation(smoke):
    _, rows, baseline = smoke
    (b,) = baseline
    mine = next(r for r in rows if r["config"].label == "segments=4" and r["config"].points == 1)
    # same discretised energy, two solvers: the errors against the reference agree to the
    # solvers' tolerances (SLSQP ftol 1e-12 → ~1e-6 relative in du), far below the 4e-2
    # discretisation error itself
    assert b["error_du"] == pytest.approx(mine["error_du"], rel=1e-3)
    assert b["error_n"] == pytest.approx(mine["error_n"], rel=1e-3)


def test_bench_sweep_runs_and_reports_the_joint_newton_path(capsys):
    bench_sweep = _script("bench_sweep")
    bench_sweep.main(["--repeat", "1", "--saturated"])
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == 4 and all("complete=True" in line for line in lines)
    # the uniaxial sweeps: one or two Newton steps an increment
    for line in lines[:2]:
        its = float(line.split(" solver iterations")[0].rsplit(" ", 1)[1])
        assert 1.0 <= its <= 2.0, line
    # the saturated ones: the joint Newton (holding the compressions) solves most increments
    for line in lines[2:]:
        solved, total = line.split("joint Newton ")[1].split(" ")[0].split("/")
        assert int(solved) >= 0.9 * int(total), line


def test_pareto_front_of_a_hand_made_ladder():
    bench = _script("bench_speed_vs_error")

    def row(label, points, seconds, error, **extra):
        return {"config": bench.Config(label, points, 0), "sweep_s": seconds,
                "error_du": error, **extra}

    rows = [row("segments=4", 1, 1.0, 1e-2),   # fastest: on the front
            row("segments=8", 1, 2.0, 1e-3),   # slower, more accurate: on
            row("segments=12", 1, 3.0, 2e-3),  # slower and less accurate than 8: off
            row("segments=16", 1, 4.0, 1e-4),  # on
            row("MX graph", 1, 0.5, 1e-4),     # a formulation row: never on the front
            row("segments=4", 15, 5.0, 1e-2),  # another NR: compared only with its own
            row("segments=8", 15, 6.0, float("nan")),        # no error: off
            row("segments=16", 15, 0.1, 1e-9, failed="x")]   # failed: off, dominates nothing
    assert bench.pareto(rows) == {0, 1, 3, 5}


def test_default_discretisation_is_the_coarsest_ladder_level_within_1e_4():
    # the accuracy criterion: max_k |du_warp − ref| / max |ref| ≤ 1e-4 against the
    # finest discretisation at a tight tolerance; the level below the default must miss it
    bench = _script("bench_speed_vs_error")
    default = presets.get(bench.PRESET).discretization.segments_per_half_wave
    coarser = max(n for n in bench.SEGMENT_LADDER if n < default)
    for points in (1, 15):
        base = presets.get(bench.PRESET).with_values({"contact.points": points, "load.steps": 4})
        ref = sweep(base.with_values({"discretization.segments_per_half_wave":
                                      bench.REFERENCE_SEGMENTS}), tol=bench.REFERENCE_TOL)
        for n, within in ((default, True), (coarser, False)):
            r = sweep(base.with_values({"discretization.segments_per_half_wave": n}))
            err = bench.relative_error(r["du_warp_m"], ref["du_warp_m"])
            assert (err <= 1e-4) == within, (points, n, err)


def test_bench_increment_calls_runs_and_the_floor_is_below_the_compiled_cost(capsys):
    _script("bench_increment_calls").main(["--calls", "20"])
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == 4
    for line in lines[1::2]:
        compiled = float(line.split("compiled per increment ")[1].split(" us")[0])
        floor = float(line.split("floor ")[1].split(" us")[0])
        assert 0 < floor < compiled, line  # the floor is a part of what an increment computes


def test_bench_fit_smoke(capsys):
    """The fit benchmark's recovery (4 loads) converges to the truth and counts one sweep per
    model evaluation (one tensile load path)."""
    import re

    _script("bench_fit").main(["--points", "4"])
    line = capsys.readouterr().out
    assert "converged True" in line
    evaluations, sweeps = map(int, re.search(r"(\d+) model evaluations, (\d+) sweeps",
                                             line).groups())
    assert evaluations == sweeps > 0
    assert float(re.search(r"worst relative error (\S+)", line).group(1)) < 1e-6


def test_compare_weaves_runs_in_its_smoke_mode(capsys):
    rows = _script("compare_weaves").main(["--smoke"])
    assert [r["preset"] for r in rows] == ["glass-case1", "twill-2-2", "satin-5"]
    assert [r["domain"] for r in rows] == ["unit-cell", "periodic-patch", "periodic-patch"]
    assert all(r["complete"] and r["rows"] == 3 for r in rows)
    assert len(capsys.readouterr().out.strip().splitlines()) == 4
