"""The speed-against-error benchmark runs in its smoke mode and measures what it says.

The smoke mode (a 4-increment path, segments 4 and 8, NR 1 and 3) must write
its CSV and figure; its error column must fall at the discretisation's
second order (doubling the segments divides the error by about 4), which a
broken error measure or a reference from the wrong model would not give.
The scipy baseline runs only where scipy is importable (a benchmark extra).
"""

import csv
import importlib.util
import sys
from pathlib import Path

import pytest

SCRIPTS = Path(__file__).resolve().parent.parent / "scripts"


@pytest.fixture(scope="module")
def smoke(tmp_path_factory):
    sys.path.insert(0, str(SCRIPTS))
    try:
        import bench_speed_vs_error as bench
    finally:
        sys.path.remove(str(SCRIPTS))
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
    sys.path.insert(0, str(SCRIPTS))
    try:
        import bench_sweep
    finally:
        sys.path.remove(str(SCRIPTS))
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
