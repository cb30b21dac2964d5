"""Shared runs and the ``check`` fixture of the physics verification tests.

Every test here compares the model with something independent of it and
records, through ``check``, what it compared with, the error it measured and
the tolerance it allowed. ``scripts/verification_report.py`` runs these tests
and writes the records to docs/verification.md, so the document lists exactly
what the suite measures.
"""

import json

import pytest

from woven_nlp import presets
from woven_nlp.loadpath import build_problem, sweep

GLASS = presets.get("glass-case1")


def scene(base=GLASS, **values):
    """A preset with dotted overrides written as double underscores."""
    return base.with_values({k.replace("__", "."): v for k, v in values.items()})


@pytest.fixture
def check(record_property):
    """check(compared_with, error, tolerance): assert error ≤ tolerance and record it."""
    recorded = []

    def record(compared_with: str, error: float, tolerance: float):
        error, tolerance = float(error), float(tolerance)
        record_property("check", json.dumps(
            {"compared_with": compared_with, "error": error, "tolerance": tolerance}))
        recorded.append(error)
        assert error <= tolerance, f"{compared_with}: error {error:.3g} > tolerance {tolerance:.3g}"

    yield record
    assert recorded, "a verification test must record what it measured"


def run(sc, loads=None):
    """(problem, result) of a scene; the problem is kept for evaluating expressions."""
    problem = build_problem(sc)
    return problem, sweep(sc, problem=problem, loads=loads)


#: The ledger configurations: (contact points, biaxial ratio, final warp load [N]).
LEDGER_CASES = [(pts, alpha, pmax) for pts in (1, 15) for alpha in (0.0, 1.0)
                for pmax in (20.0, -1.0)]
LEDGER_STEPS = (5, 10, 20)


@pytest.fixture(scope="session")
def ledger_runs():
    """{case: [(problem, result) for steps 5, 10, 20]} for every LEDGER_CASES entry."""
    return {case: [run(scene(contact__points=case[0], load__biaxial_ratio=case[1],
                             load__warp_max_N=case[2], load__steps=n))
                   for n in LEDGER_STEPS]
            for case in LEDGER_CASES}


@pytest.fixture(scope="session")
def saturated_runs(tmp_path_factory):
    """{NR: ((problem, result, log) with C = 1e-9 m, (problem, result) rigid)}, glass to 200 N."""
    out = {}
    for pts in (1, 15):
        common = dict(contact__points=pts, load__warp_max_N=200.0, load__steps=20)
        sat = scene(**common, warp__kawabata_C_m=1e-9, weft__kawabata_C_m=1e-9)
        out[pts] = (counted_run(sat, tmp_path_factory.mktemp("ipopt") / "ipopt.log"),
                    run(scene(**common, contact__compression=False)))
    return out


class EvaluationLog:
    """Counts IPOPT's evaluation errors and non-finite iterates over every solve of a problem.

    IPOPT writes each trial point whose function values are NaN or inf as
    "Cutting back alpha due to evaluation error" (or fails at the start point);
    its iteration table would show nan/inf. The log file is rewritten at every
    solve, so it is read after each one.
    """

    PATTERN = r"evaluation error|\bnan\b|\binf\b|Invalid number"

    def __init__(self, path):
        self.path = path
        self.solves = 0
        self.errors = 0
        self.lines = []

    def options(self):
        return {"ipopt.output_file": str(self.path), "ipopt.file_print_level": 5}

    def attach(self, problem):
        import re

        solve = problem.solver.solve

        def counted(*args, **kwargs):
            sol = solve(*args, **kwargs)
            text = self.path.read_text(errors="replace")
            hits = [ln for ln in text.splitlines() if re.search(self.PATTERN, ln, re.I)]
            self.errors += len(hits)
            self.lines += hits[:3]
            self.solves += 1
            return sol

        problem.solver.solve = counted
        return problem


def counted_run(sc, log_path):
    """(problem, result, log) of a scene solved with IPOPT's log inspected after each solve."""
    log = EvaluationLog(log_path)
    problem = log.attach(build_problem(sc, **log.options()))
    return problem, sweep(sc, problem=problem), log
