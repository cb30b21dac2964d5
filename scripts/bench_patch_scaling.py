"""Build and sweep time of the periodic patch against its size, and the paper's 16 × 16 NR = 15.

    python scripts/bench_patch_scaling.py [--sizes 2 4 8 16 32] [--steps 10] [--points 1]

For n × n yarns of glass-case1 (domain.kind = "periodic-patch", uniform
load, so every size solves the same physics as the unit cell) it prints the
build time (the joint Newton's functions; IPOPT only if an increment needed
it), the sweep time (rest state and ``--steps`` increments), the NLP size, how
many states the joint Newton solved, the largest disagreement with the unit
cell over the load path (relative to each column's largest value), and the
growth exponents of build and sweep time against the number of crossings
(least-squares slope of log t against log n², over the sizes ≥ 4 × 4). Then,
unless ``--no-paper``, the paper's scene: 16 × 16 yarns, NR = 15, the same
number of steps. Timings are wall-clock on a shared machine: read them as
measured, not as properties of the code.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from woven_nlp import presets
from woven_nlp.domains import nlp_size
from woven_nlp.loadpath import build_problem, sweep

#: the columns compared with the unit cell
COMPARED = ("du_warp_m", "du_weft_m", "reaction_N", "contact_a_m", "contact_b_m",
            "compression_warp_m", "energy_bending_J")


def measure(n: int, points: int, steps: int) -> dict:
    scene = presets.get("glass-case1").with_values({
        "weave.warp_count": n, "weave.weft_count": n, "contact.points": points,
        "load.steps": steps, "domain.kind": "periodic-patch"})
    t0 = time.perf_counter()
    problem = build_problem(scene)
    t1 = time.perf_counter()
    result = sweep(scene, problem=problem, progress=False)
    t2 = time.perf_counter()
    cell = sweep(scene.with_values({"domain.kind": "unit-cell"}), progress=False)
    worst = max(float(np.max(np.abs(result[c] - cell[c])) / max(np.max(np.abs(cell[c])), 1e-300))
                for c in COMPARED) if len(cell) == len(result) else float("inf")
    newton = sum(s.solution.status == "joint Newton" for s in result.states)
    return {"n": n, "crossings": n * n, "build_s": t1 - t0, "sweep_s": t2 - t1,
            "complete": result.complete, "states": len(result.states),
            "newton_states": newton, "cell_difference": worst, **nlp_size(problem)}


def growth_exponent(rows, key) -> float:
    use = [r for r in rows if r["n"] >= 4] or rows
    if len(use) < 2:
        return float("nan")
    x = np.log([r["crossings"] for r in use])
    y = np.log([r[key] for r in use])
    return float(np.polyfit(x, y, 1)[0])


def report(m: dict, label: str) -> str:
    return (f"{label:>10s}: build {m['build_s']:8.2f} s, sweep {m['sweep_s']:8.2f} s, "
            f"{m['variables']:7d} variables, {m['constraints']:6d} constraints, "
            f"border system {m.get('border_unknowns', 0):6d}, joint Newton "
            f"{m['newton_states']}/{m['states']} states, vs unit cell "
            f"{m['cell_difference']:.1e}, complete={m['complete']}")


def main(argv=None) -> list[dict]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[2, 4, 8, 16, 32])
    parser.add_argument("--steps", type=int, default=10)
    parser.add_argument("--points", type=int, default=1, help="NR of the scaling series")
    parser.add_argument("--no-paper", action="store_true", help="skip the 16 x 16 NR = 15 run")
    args = parser.parse_args(argv)
    print(f"periodic patch, glass-case1, NR = {args.points}, {args.steps} load steps")
    rows = []
    for n in args.sizes:
        m = measure(n, args.points, args.steps)
        rows.append(m)
        print(report(m, f"{n}x{n}"), flush=True)
    print(f"growth exponent in the number of crossings: build "
          f"{growth_exponent(rows, 'build_s'):.2f}, sweep {growth_exponent(rows, 'sweep_s'):.2f}")
    if not args.no_paper:
        m = measure(16, 15, args.steps)
        m["paper"] = True
        rows.append(m)
        print(report(m, "paper"), f"(16 x 16 yarns, NR = 15, {args.steps} steps)")
    return rows


if __name__ == "__main__":
    main()
