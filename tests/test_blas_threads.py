"""BLAS's threads beside the package's own (woven_nlp.numerics.blas_threads): inside a solve the
BLAS libraries run max(1, cores // k) threads with k threads of the package's own, a
study's worker one, and the caller's setting comes back afterwards.

Reference: threadpoolctl.threadpool_info(), read inside the solve (each BLAS library's
own count), against the formula on os.sched_getaffinity's cores."""

import os
import threading

import pytest
import scipy.sparse.linalg  # noqa: F401  (SciPy's BLAS loaded before the fixture sets it)
import threadpoolctl

from woven_nlp.numerics import blas_threads
from woven_nlp.scene import presets
from woven_nlp.loading.loadpath import build_problem, sweep
from woven_nlp.numerics.state import Settings
from woven_nlp.study import loads_study, worker

CELL = presets.get("glass-case1").with_values({
    "contact.points": 1, "load.steps": 2, "discretization.segments_per_half_wave": 8})
PATCH = CELL.with_values({"weave.warp_count": 2, "weave.weft_count": 2,
                          "domain.kind": "periodic-patch"})
START = 4  # BLAS threads before each test (above the cores here, whatever the machine)


def blas_counts() -> list[int]:
    return [i["num_threads"] for i in threadpoolctl.threadpool_info() if i["user_api"] == "blas"]


@pytest.fixture
def many_blas_threads(monkeypatch):
    for name in blas_threads.USER_VARIABLES:
        monkeypatch.delenv(name, raising=False)
    with threadpoolctl.threadpool_limits(START, user_api="blas"):
        assert blas_counts() and set(blas_counts()) == {START}
        yield


def during_solves(problem) -> list[list[int]]:
    """The BLAS counts seen at each increment solve of ``problem`` (recorded)."""
    seen, solve = [], problem.solve_increment

    def recorded(*args, **kwargs):
        seen.append(blas_counts())
        return solve(*args, **kwargs)

    problem.solve_increment = recorded
    return seen


def cores() -> int:
    return len(os.sched_getaffinity(0))


@pytest.mark.parametrize("threads", [1, 2])
def test_a_patch_solves_with_blas_beside_its_threads(many_blas_threads, threads):
    problem = build_problem(PATCH, settings=Settings(threads=threads))
    seen = during_solves(problem)
    result = sweep(PATCH, problem=problem)
    assert result.complete and seen
    expected = min(START, max(1, cores() // threads))
    assert all(set(s) == {expected} for s in seen)
    assert set(blas_counts()) == {START}  # the caller's setting back


def test_a_study_worker_solves_with_one_blas_thread(many_blas_threads, monkeypatch):
    study = loads_study("""
[study]
scene = "glass-case1"
method = "grid"
[set]
"contact.points" = 1
"load.steps" = 2
"discretization.segments_per_half_wave" = 8
[vary]
"warp.bending_stiffness_Nm2" = { values = [2.5e-7, 3.1e-7] }
[outputs]
columns = ["du_warp_m"]
at_load_N = [20.0]
""")
    seen, real = [], worker.sweep

    def recorded(*args, **kwargs):
        seen.append(blas_counts())
        return real(*args, **kwargs)

    monkeypatch.setattr(worker, "sweep", recorded)
    worker.clear_cache()
    chunk = worker.run_chunk(worker.Task(study.scene, list(enumerate(
        [{"warp.bending_stiffness_Nm2": 2.5e-7}, {"warp.bending_stiffness_Nm2": 3.1e-7}])),
        study.outputs))
    worker.clear_cache()
    assert [r["status"] for r in chunk.rows] == ["ok", "ok"]
    assert seen == [[1] * len(blas_counts())] * 2
    assert set(blas_counts()) == {START}


def test_limits_nest_and_the_outermost_restores(many_blas_threads):
    n = len(blas_counts())
    with blas_threads.limited(1):
        with blas_threads.limited(3):  # the smallest in force holds
            assert blas_counts() == [1] * n
        assert blas_counts() == [1] * n
    with blas_threads.limited(3):
        assert blas_counts() == [3] * n
    assert blas_counts() == [START] * n


def test_off_the_main_thread_nothing_changes(many_blas_threads):
    seen = []

    def other():
        with blas_threads.limited(1):
            seen.append(blas_counts())

    t = threading.Thread(target=other)
    t.start()
    t.join(10)
    assert seen == [[START] * len(blas_counts())] and set(blas_counts()) == {START}


def test_a_users_blas_variable_is_left_alone(many_blas_threads, monkeypatch):
    monkeypatch.setenv("OPENBLAS_NUM_THREADS", "3")
    with blas_threads.limited(1):
        assert set(blas_counts()) == {START}
    assert blas_threads.blas_limit(2) == max(1, cores() // 2)
    assert blas_threads.blas_limit(10 * cores()) == 1
