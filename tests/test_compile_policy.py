"""A study's compile policy (woven_nlp.numerics.compiled_code.CompilePolicy in the study worker):
a topology runs in CasADi's virtual machine until it has served the policy's count of
variants, is compiled once then, and every row is the virtual machine's to the last bit.

Reference: the same variants swept on a problem that never compiles."""

import pytest

import woven_nlp.numerics.compiled_code
from woven_nlp.scene import presets
from woven_nlp.numerics.compiled_code import CompilePolicy, compiler
from woven_nlp.loading.loadpath import build_problem, sweep
from woven_nlp.results.sweep_result import COLUMNS, TIMING_COLUMNS
from woven_nlp.study import worker

BASE = presets.get("glass-case1").with_values({
    "contact.points": 1, "load.steps": 6, "discretization.segments_per_half_wave": 12})
SCENES = [BASE.with_values({"warp.bending_stiffness_Nm2": b})
          for b in (2.5e-7, 2.8e-7, 3.1e-7, 3.4e-7, 3.7e-7)]
TOL = 1e-10
NAMES = ("check", "schur_step", "outputs")


def rows(result):
    return [{c: r[c] for c in COLUMNS if c not in TIMING_COLUMNS} for r in result.rows]


def is_c_code(problem) -> bool:
    return all(problem.increment.functions[n].is_a("External") for n in NAMES)


@pytest.fixture(scope="module")
def reference():
    problem = build_problem(SCENES[0], tol=TOL)
    out = []
    for scene in SCENES:
        problem.rebind(scene)
        out.append(rows(sweep(scene, tol=TOL, problem=problem, progress=False)))
    return out


@pytest.fixture
def fresh_worker(tmp_path, monkeypatch):
    monkeypatch.setenv("WOVEN_NLP_CACHE", str(tmp_path / "cache"))
    worker.clear_cache()
    yield
    worker.clear_cache()
    worker._CACHE.policy = CompilePolicy()


@pytest.mark.skipif(compiler() is None, reason="no C compiler on this machine")
def test_a_topology_compiles_once_at_the_policys_count_with_the_same_rows(
        reference, fresh_worker, monkeypatch):
    worker._CACHE.policy = CompilePolicy(after=3)
    compiles = []
    real = woven_nlp.numerics.compiled_code.compiled
    monkeypatch.setattr("woven_nlp.solve.cell.increment.compiled",
                        lambda f: compiles.append(f.name()) or real(f))
    for k, scene in enumerate(SCENES, start=1):
        problem, built = worker.cached_problem(scene, TOL)
        assert built == (k == 1)
        assert is_c_code(problem) == (k >= 3)  # compiled before the third variant's sweep
        result = sweep(scene, tol=TOL, problem=problem, progress=False)
        assert problem.compiled_increments == len(result) - 1  # the compiled path
        assert rows(result) == reference[k - 1]  # bit for bit
    assert sorted(compiles) == sorted(f"increment_{n}" for n in NAMES)  # once each


def test_a_short_study_never_compiles(reference, fresh_worker, monkeypatch):
    def no_compile(*args, **kwargs):
        raise AssertionError("compiled")

    monkeypatch.setattr(woven_nlp.numerics.compiled_code.subprocess, "run", no_compile)
    monkeypatch.setattr("woven_nlp.solve.cell.increment.compiled", no_compile)
    assert len(SCENES) < woven_nlp.numerics.compiled_code.COMPILE_AFTER_VARIANTS
    for k, scene in enumerate(SCENES):
        problem, _ = worker.cached_problem(scene, TOL)
        assert not is_c_code(problem)
        assert rows(sweep(scene, tol=TOL, problem=problem, progress=False)) == reference[k]
