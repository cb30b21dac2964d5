"""Build and sweep time of glass-case1 at 101 increments, punctual and NR = 15.

    python scripts/bench_sweep.py [--repeat N] [--no-newton | --both]

Prints the median of N runs (build: model, IPOPT solver and the joint Newton
functions; sweep: rest state and 100 increments) and solver iterations per
increment (Newton steps or IPOPT iterations), with the Newton paths (the
default: woven_nlp.increment per increment, the active-set Newton and IPOPT
as its fallbacks), without them (``--no-newton``: IPOPT only), or both.
Targets: sweep ≤ 25 ms punctual and ≤ 60 ms with NR = 15, build ≤ 0.5 s.
"""

from __future__ import annotations

import argparse
import statistics
import time

from woven_nlp import presets
from woven_nlp.loadpath import build_problem, sweep


def measure(points: int, repeat: int, newton: bool = True) -> dict:
    scene = presets.get("glass-case1").with_values({"contact.points": points, "load.steps": 100})
    builds, sweeps = [], []
    for _ in range(repeat):
        t0 = time.perf_counter()
        problem = build_problem(scene, newton=newton)
        t1 = time.perf_counter()
        result = sweep(scene, problem=problem, progress=False)
        t2 = time.perf_counter()
        builds.append(t1 - t0)
        sweeps.append(t2 - t1)
    its = sum(result["iterations"][1:]) / (len(result) - 1)
    return {"points": points, "newton": newton, "build_s": statistics.median(builds),
            "sweep_s": statistics.median(sweeps), "iterations_per_increment": its,
            "complete": result.complete}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    mode = parser.add_mutually_exclusive_group()
    mode.add_argument("--no-newton", action="store_true", help="IPOPT only")
    mode.add_argument("--both", action="store_true", help="with and without the Newton path")
    args = parser.parse_args(argv)
    variants = (True, False) if args.both else (not args.no_newton,)
    for newton in variants:
        for nr in (1, 15):
            m = measure(nr, args.repeat, newton)
            label = "Newton+IPOPT" if newton else "IPOPT only  "
            print(f"glass-case1 NR={m['points']:2d} {label}: build {1e3 * m['build_s']:7.1f} ms, "
                  f"sweep (101 increments) {1e3 * m['sweep_s']:7.1f} ms, "
                  f"{m['iterations_per_increment']:.2f} solver iterations/increment, "
                  f"complete={m['complete']}")


if __name__ == "__main__":
    main()
