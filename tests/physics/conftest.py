"""Shared runs and the ``check`` fixture of the physics verification tests.

Every test here compares the model with something independent of it and
records, through ``check``, what it compared with, the error it measured and
the tolerance it allowed. ``scripts/verification_report.py`` runs these tests
and writes the records to docs/verification.md, so the document lists exactly
what the suite measures.
"""

import json

import pytest

from physics_support import LEDGER_CASES, LEDGER_STEPS, counted_run, run, scene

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
