"""Cost of a fit and coverage of its intervals (docs/guides/fitting.md).

Recovery: the PET preset with punctual contact and 16 segments per half-wave,
the warp's and weft's elongation at 8 loads to 5 N (noise-free, from the
model), warp B, warp K and the weft spacing started a factor 2 away. Prints
the iterations, model evaluations, sweeps, Jacobians, wall time, the cost in
sweeps (wall time / the time of one build + sweep) and the worst relative error.

Coverage (``--coverage N``): the same fit with 1 % Gaussian noise (of each
column's largest value, stated to the fit) over N seeds, started at the
truth; prints the share of the 95 % intervals that hold the true values.

    OPENBLAS_NUM_THREADS=1 python scripts/bench_fit.py [--coverage 20]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import scipy.optimize  # noqa: F401  (imported before timing: its import is not the fit's cost)

from woven_nlp import build_problem, fit, sweep
from woven_nlp.scene import presets
from woven_nlp.fitting.fit_data import parse_curve
from woven_nlp.fitting.fitting import model_curve_text

KEYS = ["warp.bending_stiffness_Nm2", "warp.kawabata_K_m_per_N", "weave.weft_spacing_m"]
START_FACTORS = np.array([2.0, 0.5, 2.0])


def scene(segments: int = 16):
    return presets.get("pet").with_values({"contact.points": 1,
                                           "discretization.segments_per_half_wave": segments})


def curve_text(truth, loads, noise_fraction=0.0, rng=None) -> str:
    return model_curve_text(truth, loads, noise_fraction=noise_fraction, rng=rng)


def truth_values(truth) -> np.ndarray:
    return np.array([truth.warp.bending_stiffness_Nm2, truth.warp.kawabata_K_m_per_N,
                     truth.weave.weft_spacing_m])


def recovery(points: int = 8, segments: int = 16) -> dict:
    truth = scene(segments)
    loads = [0.0, *np.linspace(5.0 / points, 5.0, points)]
    curve = parse_curve(curve_text(truth, loads), "recovery")
    true = truth_values(truth)
    start = truth.with_values(dict(zip(KEYS, true * START_FACTORS)))
    t0 = time.perf_counter()
    problem = build_problem(start)
    sweep(start, problem=problem, loads=loads, progress=False)
    one_sweep = time.perf_counter() - t0
    res = fit(start, [curve], KEYS)
    return {"iterations": res.iterations, "evaluations": res.evaluations,
            "sweeps": res.sweeps, "jacobians": res.jacobians, "wall_s": res.wall_seconds,
            "one_sweep_s": one_sweep, "cost_in_sweeps": res.wall_seconds / one_sweep,
            "max_rel_error": float(np.max(np.abs(res.values / true - 1.0))),
            "converged": res.converged}


def coverage(seeds: int, points: int = 8, segments: int = 16) -> dict:
    truth = scene(segments)
    loads = [0.0, *np.linspace(5.0 / points, 5.0, points)]
    true = truth_values(truth)
    hits, total, unconverged = 0, 0, 0
    for seed in range(seeds):
        text = curve_text(truth, loads, 0.01, np.random.default_rng(seed))
        res = fit(truth, [parse_curve(text, f"seed {seed}")], KEYS)
        unconverged += not res.converged
        low, high = res.ci95
        hits += int(np.sum((low <= true) & (true <= high)))
        total += true.size
    return {"seeds": seeds, "intervals": total, "inside": hits, "rate": hits / total,
            "unconverged": unconverged}


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--coverage", type=int, default=0, metavar="SEEDS")
    ap.add_argument("--points", type=int, default=8)
    args = ap.parse_args(argv)
    r = recovery(args.points)
    print(f"recovery of {', '.join(KEYS)} from a factor 2 away: converged {r['converged']}, "
          f"{r['iterations']} iterations, {r['evaluations']} model evaluations, "
          f"{r['sweeps']} sweeps, {r['jacobians']} Jacobians, wall {r['wall_s']:.2f} s "
          f"= {r['cost_in_sweeps']:.0f} x one build + sweep ({1e3 * r['one_sweep_s']:.0f} ms); "
          f"worst relative error {r['max_rel_error']:.1e}")
    if args.coverage:
        c = coverage(args.coverage, args.points)
        print(f"coverage at 1 % noise: {c['inside']} of {c['intervals']} 95 % intervals hold "
              f"the truth ({100 * c['rate']:.1f} %) over {c['seeds']} seeds; "
              f"{c['unconverged']} fits unconverged")


if __name__ == "__main__":
    main()
