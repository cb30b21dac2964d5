"""Cost of the Jacobian of every result column in ten scene parameters, relative to the sweep.

    python scripts/bench_sensitivity.py [--preset NAME] [--steps K] [--repeat N]

For NR = 1 and NR = 15 prints the median over N runs of: the sweep (rest
state and K increments, model and solver built), the derivatives of all
differentiable columns (woven_nlp.sensitivities.OUTPUTS) in ten parameters at
every increment (derivative functions built), their ratio, and for comparison
the cost of the same Jacobian by central differences (20 extra sweeps).
"""

from __future__ import annotations

import argparse
import statistics
import time

from woven_nlp import presets
from woven_nlp.loadpath import build_problem, sweep
from woven_nlp.sensitivities import sensitivity

TEN = ["warp.diameter_m", "warp.tensile_modulus_Pa", "warp.bending_stiffness_Nm2",
       "warp.kawabata_C_m", "warp.kawabata_K_m_per_N", "weft.tensile_modulus_Pa",
       "weft.bending_stiffness_Nm2", "warp.transverse_modulus_Pa", "weave.weft_spacing_m",
       "load.biaxial_ratio"]


def measure(preset: str, points: int, steps: int, repeat: int) -> dict:
    scene = presets.get(preset).with_values({"contact.points": points, "load.steps": steps})
    sweeps, derivs = [], []
    for _ in range(repeat):
        t0 = time.perf_counter()
        problem = build_problem(scene)
        result = sweep(scene, problem=problem, progress=False)
        t1 = time.perf_counter()
        sens = sensitivity(scene, TEN, result=result, problem=problem)
        t2 = time.perf_counter()
        sweeps.append(t1 - t0)
        derivs.append(t2 - t1)
    s, d = statistics.median(sweeps), statistics.median(derivs)
    return {"sweep_s": s, "jacobian_s": d, "ratio": d / s, "outputs": len(sens.outputs),
            "flagged": sum(bool(f) for f in sens.flags), "rows": len(sens.flags)}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--preset", default="glass-case1")
    parser.add_argument("--steps", type=int, default=50)
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args(argv)
    for nr in (1, 15):
        m = measure(args.preset, nr, args.steps, args.repeat)
        print(f"{args.preset} NR={nr:2d}, {args.steps} increments: sweep {1e3 * m['sweep_s']:7.1f} ms, "
              f"Jacobian of {m['outputs']} columns x {len(TEN)} parameters at {m['rows']} rows "
              f"{1e3 * m['jacobian_s']:7.1f} ms; ratio {m['ratio']:.2f} "
              f"(central differences: 20 sweeps = {20 * m['sweep_s']:.2f} s); "
              f"{m['flagged']} flagged rows")


if __name__ == "__main__":
    main()
