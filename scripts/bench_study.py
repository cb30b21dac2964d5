"""Study throughput: variants per second per core, worker scaling, Dask against the pool.

    python scripts/bench_study.py [--variants N] [--repeat R] [--smoke] [--compiled-code]
    python scripts/bench_study.py --cold-studies [--samples 40] [--repeat R]

glass-case1 on the unit cell, punctual, default mesh (96 segments), 101 load
points (100 increments), the warp's bending stiffness varied (one topology):

1. throughput after the build: N variants solved in this process on one built
   problem (woven_nlp.study.worker.run_variant, the problem rebound per variant),
   variants/s per core; target >= 100;
   and the engine's part alone: each variant rebound to one built problem and swept
   (Problem.rebind, then sweep with the study's loads), in CasADi's virtual machine
   and, with ``--compiled-code``, with the joint Newton as C code
   (Settings.compiled_code; compiled once into the cache before the timing);
2. the same study by ``run_study`` on 1 and on 2 worker processes (each worker
   builds once), wall time and speed-up; target >= 1.7;
3. a Dask LocalCluster of 2 worker processes (one thread each) against the
   process pool of 2 on the same study; target within 20 %;
4. where one variant's time goes: cProfile of one sweep on the built problem,
   the functions with the most own time.

Each figure is the best of ``--repeat`` runs (the machine may be shared).
``--smoke``: 12 segments, 5 increments, a few variants (a test runs it).

``--cold-studies`` measures instead a study that varies a spacing against one that
varies material constants only: a ``--samples``-variant Latin hypercube over
``warp.bending_stiffness_Nm2`` and ``weave.weft_spacing_m`` against one over
``warp.bending_stiffness_Nm2`` and ``warp.tensile_modulus_Pa`` (glass-case1, NR = 1,
24 segments, 100 increments, ``run_study`` on 1 worker in this process), each run on
an empty compiled-code cache (a fresh ``WOVEN_NLP_CACHE``) and with no built problem
kept: wall time (median and range of ``--repeat`` runs), variants/s, builds, and the
libraries the cache holds afterwards; then the compile policy's break-even count on
24 and 96 segments (:func:`compile_cost`).
"""

from __future__ import annotations

import argparse
import cProfile
import io
import pstats
import tempfile
import time
from pathlib import Path

from woven_nlp.loading.loadpath import build_problem, sweep
from woven_nlp.numerics.state import Settings
from woven_nlp.study import default_executor, loads_study, run_study
from woven_nlp.study.outputs import sweep_loads
from woven_nlp.study.sampling import variants
from woven_nlp.study.worker import cached_problem, clear_cache, run_variant

STUDY = """
[study]
scene = "glass-case1"
method = "lhs"
samples = {samples}
seed = 1

[set]
"contact.points" = 1
"load.steps" = {steps}
"discretization.segments_per_half_wave" = {segments}

[vary]
"warp.bending_stiffness_Nm2" = {{ distribution = "uniform", low = 2.5e-7, high = 3.7e-7 }}
{second}

[outputs]
columns = ["du_warp_m", "reaction_N"]
at_load_N = [{top}]
curves = false
"""


#: the second varied key of each cold study
SECOND = {
    "spacing": '"weave.weft_spacing_m" = { distribution = "uniform", low = 1.2e-3, high = 1.6e-3 }',
    "material": '"warp.tensile_modulus_Pa" = { distribution = "uniform", low = 1.6e9, high = 2.2e9 }',
}


def cold_studies(samples: int, repeat: int) -> dict:
    """Wall times of the spacing and the material study, each on an empty cache and with
    no built problem kept (module docstring), ``repeat`` runs each, alternated."""
    import os
    import statistics

    # each a study of STUDY at 100 increments and 24 segments with its second varied key
    studies = {k: loads_study(STUDY.format(samples=samples, steps=100, segments=24, top=20.0,
                                           second=v)) for k, v in SECOND.items()}
    walls = {k: [] for k in studies}
    runs = {}
    for _ in range(repeat):
        for kind, study in studies.items():
            with tempfile.TemporaryDirectory() as cache, tempfile.TemporaryDirectory() as out:
                os.environ["WOVEN_NLP_CACHE"] = cache
                clear_cache()
                t0 = time.perf_counter()
                run = run_study(study, Path(out), workers=1)
                walls[kind].append(time.perf_counter() - t0)
                libraries = len(list(Path(cache).glob("*.so")))
            assert run.failed == 0, f"{kind}: {run.failed} variants failed"
            runs[kind] = (sum(run.builds.values()), libraries, run.cpu_seconds)
    figures = {}
    for kind, w in walls.items():
        med = statistics.median(w)
        builds, libraries, cpu = runs[kind]
        figures[kind] = {"median_s": med, "min_s": min(w), "max_s": max(w),
                         "per_s": samples / med, "builds": builds, "libraries": libraries,
                         "cpu_s": cpu}
        print(f"{kind} study ({samples} variants, cold cache, 1 worker): median {med:.3f} s "
              f"(range {min(w):.3f}-{max(w):.3f} s over {len(w)} runs), "
              f"{samples / med:.1f} variants/s, {builds} builds, {libraries} libraries cached; "
              f"the worker's CPU time {cpu:.3f} s in the last run")
    ratio = figures["spacing"]["median_s"] / figures["material"]["median_s"]
    figures["ratio"] = ratio
    print(f"spacing / material wall time: {ratio:.2f} (target <= 2); spacing study "
          f"{figures['spacing']['per_s']:.1f} variants/s per core (target >= 50)")
    return figures


def compile_cost(segments: int, repeat: int) -> dict:
    """The compile policy's figures (woven_nlp.numerics.compiled_code.COMPILE_AFTER_VARIANTS): C,
    the seconds Problem.use_compiled_code takes on an empty cache, the median sweep in the
    virtual machine and as C code (glass-case1, NR = 1, 100 increments), and the
    break-even count n* = C / (t_vm - t_c)."""
    import os
    import statistics

    scene = make_study(2, False).scene.with_values(
        {"discretization.segments_per_half_wave": segments})
    with tempfile.TemporaryDirectory() as cache:
        os.environ["WOVEN_NLP_CACHE"] = cache
        vm = build_problem(scene, tol=1e-10, settings=Settings(tol=1e-10))
        code = build_problem(scene, tol=1e-10, settings=Settings(tol=1e-10))
        t0 = time.perf_counter()
        code.use_compiled_code()
        compile_s = time.perf_counter() - t0
        times = {}
        for name, problem in (("vm", vm), ("code", code)):
            sweep(scene, tol=1e-10, problem=problem, progress=False)
            runs = []
            for _ in range(max(5, 5 * repeat)):
                t0 = time.perf_counter()
                sweep(scene, tol=1e-10, problem=problem, progress=False)
                runs.append(time.perf_counter() - t0)
            times[name] = statistics.median(runs)
    saving = times["vm"] - times["code"]
    n_star = compile_s / saving if saving > 0 else float("inf")
    print(f"compile policy, {segments} segments: compile {compile_s:.2f} s, sweep "
          f"{1e3 * times['vm']:.2f} ms in the virtual machine and {1e3 * times['code']:.2f} ms "
          f"as C code (medians): break-even n* = {n_star:.0f} variants")
    return {"compile_s": compile_s, "vm_s": times["vm"], "code_s": times["code"],
            "n_star": n_star}


def make_study(samples: int, smoke: bool):
    return loads_study(STUDY.format(samples=samples, steps=4 if smoke else 100,
                                    segments=12 if smoke else 96, top=20.0, second=""))


def throughput(study, repeat: int) -> dict:
    """Variants per second in this process, after the build (one core): the best of
    ``repeat`` passes over the variants; and the bare sweeps of the same scenes on the
    same problem (the rest is the study's own work per variant)."""
    clear_cache()
    todo = variants(study)
    t0 = time.perf_counter()
    run_variant(study.scene, 0, todo[0], study.outputs, 1e-10)  # the build and first sweep
    first = time.perf_counter() - t0
    passes, bare = [], []
    scenes = [study.scene.with_values(v) for v in todo[1:]]
    for _ in range(repeat):
        t1 = time.perf_counter()
        for i, values in enumerate(todo[1:], start=1):
            row, _, built = run_variant(study.scene, i, values, study.outputs, 1e-10)
            assert row["status"] == "ok" and not built, row
        passes.append(time.perf_counter() - t1)
        t1 = time.perf_counter()
        for scene in scenes:
            problem, _ = cached_problem(scene, 1e-10)
            sweep(scene, problem=problem, loads=sweep_loads(scene, study.outputs), progress=False)
        bare.append(time.perf_counter() - t1)
    n = len(todo) - 1
    best = min(passes)
    return {"first_s": first, "variants": n, "seconds": best, "per_s": n / best,
            "sweep_s": min(bare) / n}


def engine_throughput(study, repeat: int, compiled_code: bool) -> dict:
    """Variants per second of rebind + sweep on one built problem (one core), the best
    of ``repeat`` passes; the build (and any compile) before the timing."""
    todo = variants(study)
    scenes = [study.scene.with_values(v) for v in todo]
    problem = build_problem(scenes[0], tol=1e-10,
                            settings=Settings(tol=1e-10, compiled_code=compiled_code))
    loads = sweep_loads(scenes[0], study.outputs)
    sweep(scenes[0], problem=problem, loads=loads, progress=False)
    passes = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        for scene in scenes[1:]:
            problem.rebind(scene)
            result = sweep(scene, problem=problem, loads=loads, progress=False)
            assert result.complete, result.stopped
        passes.append(time.perf_counter() - t0)
    n = len(scenes) - 1
    return {"variants": n, "seconds": min(passes), "per_s": n / min(passes),
            "compiled": problem.compiled_increments == len(loads) - 1}


def timed_run(study, executor=None, workers=None, repeat: int = 1) -> tuple[float, object]:
    """(wall time, run) of the fastest of ``repeat`` runs (each into a fresh folder)."""
    best = None
    for _ in range(repeat):
        with tempfile.TemporaryDirectory() as out:
            t0 = time.perf_counter()
            run = run_study(study, Path(out), executor=executor, workers=workers)
            wall = time.perf_counter() - t0
        if best is None or wall < best[0]:
            best = (wall, run)
    return best


def profile(study, top: int) -> str:
    """cProfile of one variant's sweep on the built problem: own time per function."""
    scene = study.scene.with_values(variants(study)[0])
    problem, _ = cached_problem(scene, 1e-10)
    loads = sweep_loads(scene, study.outputs)
    sweep(scene, problem=problem, loads=loads, progress=False)
    prof = cProfile.Profile()
    prof.enable()
    sweep(scene, problem=problem, loads=loads, progress=False)
    prof.disable()
    buf = io.StringIO()
    pstats.Stats(prof, stream=buf).sort_stats("tottime").print_stats(top)
    return buf.getvalue()


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--variants", type=int, default=200, help="variants of the scaling runs")
    ap.add_argument("--smoke", action="store_true", help="a tiny run (the test)")
    ap.add_argument("--repeat", type=int, default=3, help="runs of each measurement (best kept)")
    ap.add_argument("--profile-lines", type=int, default=25)
    ap.add_argument("--compiled-code", action="store_true",
                    help="also the engine with the joint Newton as C code (Settings.compiled_code)")
    ap.add_argument("--cold-studies", action="store_true",
                    help="only the spacing study against the material study, cold cache")
    ap.add_argument("--samples", type=int, default=40, help="variants of each cold study")
    args = ap.parse_args(argv)
    if args.cold_studies:
        figures = cold_studies(args.samples, args.repeat)
        figures["compile"] = {n: compile_cost(n, args.repeat) for n in (24, 96)}
        return figures
    n = 6 if args.smoke else args.variants
    repeat = 1 if args.smoke else args.repeat
    study = make_study(n if args.smoke else 41, args.smoke)
    tp = throughput(study, repeat)
    print(f"throughput after the build: {tp['per_s']:.1f} variants/s per core "
          f"({tp['variants']} variants in {tp['seconds']:.3f} s, "
          f"{1e3 * tp['seconds'] / tp['variants']:.2f} ms each, of which the bare sweep "
          f"{1e3 * tp['sweep_s']:.2f} ms; build and first variant {tp['first_s']:.3f} s); "
          "target >= 100")
    engine = {}
    for code in (False, True) if args.compiled_code else (False,):
        eng = engine[("virtual machine", "C code")[code]] = engine_throughput(study, repeat, code)
        print(f"  the engine alone (rebind + sweep, {'C code' if code else 'virtual machine'}): "
              f"{eng['per_s']:.1f} variants/s per core ({1e3 * eng['seconds'] / eng['variants']:.2f}"
              f" ms each, every increment on the compiled path: {eng['compiled']}); target >= 100")
    big = make_study(n, args.smoke)
    serial_s, serial = timed_run(big, workers=1, repeat=repeat)
    pool, close = default_executor(workers=2)
    try:
        timed_run(make_study(2, args.smoke), executor=pool)  # start the workers
        pool_s, pooled = timed_run(big, executor=pool, repeat=repeat)
    finally:
        close()
    print(f"{n} variants: 1 worker {serial_s:.3f} s, 2 workers {pool_s:.3f} s "
          f"(workers started and built beforehand): speed-up {serial_s / pool_s:.2f}; "
          f"target >= 1.7; the workers' CPU time {serial.cpu_seconds:.3f} s and "
          f"{pooled.cpu_seconds:.3f} s (CPU / wall {serial.cpu_seconds / serial_s:.2f} and "
          f"{pooled.cpu_seconds / pool_s:.2f}: below 1 and 2, the workers waited for a core)")
    figures = {"throughput": tp, "engine": engine, "serial_s": serial_s, "pool_s": pool_s,
               "failed": serial.failed + pooled.failed}
    try:
        import distributed
    except ImportError:
        print("Dask LocalCluster: not measured (pip install 'woven_nlp[dask]')")
    else:
        # the smoke run: threads in this process (starting worker processes is slow)
        with distributed.LocalCluster(n_workers=2, threads_per_worker=1,
                                      processes=not args.smoke,
                                      dashboard_address="127.0.0.1:0") as cluster, \
                distributed.Client(cluster) as client:
            executor = client.get_executor()
            timed_run(make_study(2, args.smoke), executor=executor)  # import and build
            dask_s, dasked = timed_run(big, executor=executor, repeat=repeat)
        print(f"Dask LocalCluster of 2 workers {dask_s:.3f} s against the process pool "
              f"{pool_s:.3f} s: {100 * (dask_s / pool_s - 1):+.0f} %; target within 20 %; "
              f"CPU / wall {dasked.cpu_seconds / dask_s:.2f}")
        figures["dask_s"] = dask_s
    print("one variant's sweep on the built problem, own time per function:")
    print(profile(study, args.profile_lines))
    return figures


if __name__ == "__main__":
    main()
