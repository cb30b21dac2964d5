"""The same yarns in three weaves: plain (glass-case1), 2/2 twill and 5-harness satin.

    python scripts/compare_weaves.py [--steps N] [--smoke]

For each preset (glass-case1, twill-2-2, satin-5; 101 increments by default):
the domain, the build and sweep times, the crimp at rest, and at the last
load the mean reaction per crossing, the reaction of the closed crossings,
the warp strain and the open crossings. ``--smoke``: punctual contact, 12
segments, 2 increments (checks that it runs, measures nothing).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from woven_nlp.scene import presets
from woven_nlp.loading.loadpath import build_problem, sweep

PRESETS = ("glass-case1", "twill-2-2", "satin-5")


def measure(name: str, steps: int, smoke: bool = False) -> dict:
    values = {"load.steps": steps}
    if smoke:
        values.update({"contact.points": 1, "discretization.segments_per_half_wave": 12})
    scene = presets.get(name).with_values(values)
    t0 = time.perf_counter()
    problem = build_problem(scene)
    t1 = time.perf_counter()
    result = sweep(scene, problem=problem, progress=False)
    t2 = time.perf_counter()
    n = np.atleast_1d(result.states[-1].values["reaction_N"])
    return {"preset": name, "domain": result.domain, "build_s": t1 - t0, "sweep_s": t2 - t1,
            "rows": len(result), "complete": result.complete,
            "rest_crimp_warp": result.rest_crimp[0], "rest_crimp_weft": result.rest_crimp[1],
            "load_N": result["load_warp_N"][-1], "reaction_N": result["reaction_N"][-1],
            "closed_reaction_N": float(np.mean(n[n > 0.0])), "open": int(np.sum(n <= 0.0)),
            "strain_warp": result["strain_warp"][-1]}


def main(argv=None) -> list[dict]:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=100)
    ap.add_argument("--smoke", action="store_true")
    args = ap.parse_args(argv)
    rows = [measure(name, 2 if args.smoke else args.steps, args.smoke) for name in PRESETS]
    print(f"{'preset':12s} {'domain':15s} {'build s':>8s} {'sweep s':>8s} {'rows':>5s} "
          f"{'rest crimp':>10s} {'P [N]':>6s} {'N mean':>8s} {'N closed':>9s} {'open':>5s} "
          f"{'strain':>8s}")
    for r in rows:
        print(f"{r['preset']:12s} {r['domain']:15s} {r['build_s']:8.3f} {r['sweep_s']:8.3f} "
              f"{r['rows']:5d} {100 * r['rest_crimp_warp']:9.3f}% {r['load_N']:6.3g} "
              f"{r['reaction_N']:8.4f} {r['closed_reaction_N']:9.4f} {r['open']:5d} "
              f"{r['strain_warp']:8.5f}")
    return rows


if __name__ == "__main__":
    main()
