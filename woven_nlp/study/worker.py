"""One worker's part of a study: a chunk of variants, solved on cached built problems.

Each worker thread keeps the problems it built, keyed by topology
(:func:`woven_nlp.solve.topology.topology_key`, on every domain), and points a cached one
at each new variant (its ``rebind``, :mod:`woven_nlp.solve.problem_contract`) instead of
building again: a study of one topology builds once per worker. The cache is per thread, since
a built problem holds preallocated buffers (a Dask worker may run several
threads), and keeps the last ``CACHE_SIZE`` topologies.

A variant that cannot be made (a SceneError, e.g. a spacing below the
diameter) or solved (a SweepError, any other exception) is a row with status
``failed`` and the reason; a sweep that stopped early is ``stopped``. A
signal (SIGINT, SIGTERM) that arrives while a variant is solved stops the
study (Interrupted) and the variant leaves no row, whatever exception the
solver turned it into, so that it is solved again on resume.
"""

from __future__ import annotations

import logging
import os
import signal
import threading
import time
from collections import OrderedDict
from contextlib import contextmanager
from dataclasses import dataclass, field

from woven_nlp.numerics.blas_threads import limited
from woven_nlp.numerics.compiled_code import CompilePolicy
from woven_nlp.loading.loadpath import build_problem, sweep
from woven_nlp.numerics.nlp import DEFAULT_TOL
from woven_nlp.results.sweep_result import ELLIPSES_OVERLAP, STRAIN_OVER, Interrupted
from woven_nlp.scene.schema import Scene
from woven_nlp.numerics.state import Settings
from woven_nlp.solve.topology import topology_key
from .outputs import curve_rows, scalars, sweep_loads
from .study_file import Outputs

log = logging.getLogger(__name__)

#: Built problems kept per worker thread (one per topology, least recently used dropped).
CACHE_SIZE = 4


@dataclass
class Task:
    """A chunk of variants: (index, overrides of the base scene) each."""

    base: Scene
    variants: list[tuple[int, dict]]
    outputs: Outputs
    tol: float = DEFAULT_TOL


@dataclass
class ChunkResult:
    rows: list[dict]                 # variant, status, reason, scalars, seconds
    curves: list[list] = field(default_factory=list)
    builds: int = 0                  # problems built for this chunk
    worker: str = ""                 # host:pid:thread of the worker that ran it
    cpu_seconds: float = 0.0         # CPU time of the worker thread on this chunk


class _Cache(threading.local):
    def __init__(self):
        self.problems: OrderedDict = OrderedDict()
        self.builds = 0
        self.policy = CompilePolicy()


_CACHE = _Cache()


def worker_name() -> str:
    return f"{os.uname().nodename}:{os.getpid()}:{threading.get_ident()}"


def cached_problem(scene: Scene, tol: float):
    """A built problem for ``scene`` (returns (problem, built now?))."""
    key = (topology_key(scene), tol)
    problems = _CACHE.problems
    problem = problems.get(key)
    if problem is None:
        # in CasADi's virtual machine until the policy compiles it (compiled_code.
        # CompilePolicy: the same rows to the last bit, never a compile per variant);
        # one thread (Settings.threads): the study's workers already share the cores
        problem = build_problem(scene, settings=Settings(tol=tol, threads=1))
        _CACHE.builds += 1
        problems[key] = problem
        while len(problems) > CACHE_SIZE:
            problems.popitem(last=False)
        _CACHE.policy.serve(problem)
        return problem, True
    problems.move_to_end(key)
    problem.rebind(scene, key[0])
    _CACHE.policy.serve(problem)
    return problem, False


def start_worker(log_level: int = logging.WARNING) -> None:
    """A pool worker's initializer: SIGINT (a Ctrl-C sent to the whole process group)
    is for the process that runs the study, which stops it and keeps the finished;
    the sweeps' advisories are logged at the study process's level (the command line
    says them once, in the validity column, not once per worker)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    logging.getLogger("woven_nlp.results.sweep_result").setLevel(log_level)


@contextmanager
def _signals_seen():
    """The signals (SIGINT, SIGTERM) that arrive in the block, whose handler is a Python
    function (the command line's raises Interrupted): each is recorded, then handed to
    that handler. A handler's exception raised inside a CasADi or IPOPT call may come
    back as another exception, or not at all: the record says the signal came."""
    seen: list[int] = []
    if threading.current_thread() is not threading.main_thread():
        yield seen
        return
    before = {sig: signal.getsignal(sig) for sig in (signal.SIGINT, signal.SIGTERM)}

    def record(signum, frame):
        seen.append(signum)
        before[signum](signum, frame)

    for sig, handler in before.items():
        if callable(handler):
            signal.signal(sig, record)
    try:
        yield seen
    finally:
        for sig, handler in before.items():
            if callable(handler):
                signal.signal(sig, handler)


def clear_cache() -> None:
    """Forget this worker thread's built problems (the next variant builds again)."""
    _CACHE.problems.clear()


def builds_so_far() -> int:
    """Problems this worker thread has built (all studies it ran)."""
    return _CACHE.builds


def run_variant(base: Scene, index: int, overrides: dict, spec: Outputs, tol: float):
    """(row, curve rows, built?) of one variant; never raises for a bad variant."""
    t0 = time.perf_counter()
    row = {"variant": index, "status": "ok", "reason": "", "validity": ""}
    curves, built = [], False
    with _signals_seen() as seen:
        try:
            scene = base.with_values(overrides)
            problem, built = cached_problem(scene, tol)
            result = sweep(scene, tol=tol, progress=False, problem=problem,
                           loads=sweep_loads(scene, spec))
            result.raise_if_interrupted()  # a signal stops the study, not only this variant
            row.update(scalars(result, spec))
            row["validity"] = row_validity(result)
            if spec.curves:
                curves = curve_rows(index, result, spec)
            if not result.complete:
                row["status"], row["reason"] = "stopped", result.stopped
        except Exception as exc:  # a failed variant is a row, never the end of the study
            log.info("variant %d failed: %s", index, exc)
            row["status"] = "failed"
            row["reason"] = f"{type(exc).__name__}: {exc}".replace("\n", " ")
    if seen:  # stopped by a signal, whatever the solver made of it: never a row
        raise Interrupted(seen[0])
    row["seconds"] = time.perf_counter() - t0
    return row, curves, built


def row_validity(result) -> str:
    """The validity of a variant: the reasons (results.validity) of any row of its sweep,
    each once, in the order of results.validity, joined by "; "."""
    return "; ".join(reason for reason in (STRAIN_OVER, ELLIPSES_OVERLAP)
                     if any(reason in r["validity"] for r in result.rows))


def run_chunk(task: Task) -> ChunkResult:
    """Solve a chunk of variants in this worker (the function sent to an executor)."""
    out = ChunkResult(rows=[], worker=worker_name())
    cpu = time.thread_time()
    with limited(1):  # a worker per core: BLAS one thread (woven_nlp.numerics.blas_threads)
        for index, overrides in task.variants:
            row, curves, built = run_variant(task.base, index, overrides, task.outputs, task.tol)
            out.rows.append(row)
            out.curves.extend(curves)
            out.builds += built
    out.cpu_seconds = time.thread_time() - cpu
    return out
