"""Cost of the Jacobian of every result column in ten scene parameters, relative to the sweep.

    python scripts/bench_sensitivity.py [--preset NAME] [--steps K] [--repeat N]
                                        [--patch WARPS WEFTS] [--weave PATTERN]

For NR = 1 and NR = 15 prints the median over N runs of: the sweep (rest
state and K increments, model and solver built), the derivatives of all
differentiable columns (woven_nlp.derivatives.sensitivities.OUTPUTS) in ten parameters at
every increment (derivative functions built), their ratio, and for comparison
the cost of the same Jacobian by central differences (20 extra sweeps).
With ``--patch K J`` the scene is a K × J periodic patch whose warps are pulled
unevenly (factors 1, 1.2, 1, 1.2, ...), and the first warp's load factor
replaces load.biaxial_ratio among the ten parameters; the derivative time is
then also split into the functions' build (first call) and their evaluation
(a second call on the same problem). A patch's derivatives share the states among
threads (``--threads``, default 0: one per core, woven_nlp.numerics.state.Settings.threads);
their CPU time, summed over the threads, is printed too. A patch's derivative functions
are kept for the next problem of the same structure (woven_nlp.derivatives.patch_sensitivity), so
only the first repeat builds them: its ratio, both times measured in a fresh process,
is printed apart ("first repeat"). ``--weave PATTERN`` (``weave.pattern``, e.g. twill-2/1)
solves a weave other than plain: under uniform load on one repeat of it standing for a
scene of four repeats each way, with ``--patch`` on the patch of those yarns (multiples of
the repeat); its rest arcs are calibrated per interval, and so differentiated
(woven_nlp.derivatives.weave_rest_derivative).
"""

from __future__ import annotations

import argparse
import statistics
import time

from woven_nlp.scene import presets
from woven_nlp.loading.loadpath import build_problem, sweep
from woven_nlp.derivatives.sensitivities import sensitivity
from woven_nlp.numerics.state import Settings
from woven_nlp.scene.weaves import smallest_repeat

TEN = ["warp.diameter_m", "warp.tensile_modulus_Pa", "warp.bending_stiffness_Nm2",
       "warp.kawabata_C_m", "warp.kawabata_K_m_per_N", "weft.tensile_modulus_Pa",
       "weft.bending_stiffness_Nm2", "warp.transverse_modulus_Pa", "weave.weft_spacing_m",
       "load.biaxial_ratio"]


def measure(preset: str, points: int, steps: int, repeat: int, patch=None,
            threads: int = 0, weave: str | None = None) -> dict:
    values = {"contact.points": points, "load.steps": steps}
    params = TEN
    if weave:
        rows, cols = smallest_repeat(weave).shape
        values.update({"weave.pattern": weave, "weave.warp_count": 4 * rows,
                       "weave.weft_count": 4 * cols})
    if patch:
        k, j = patch
        values.update({"weave.warp_count": k, "weave.weft_count": j,
                       "domain.kind": "periodic-patch",
                       "load.warp_factors": [1.0 + 0.2 * (i % 2) for i in range(k)]})
        params = TEN[:-1] + ["load.warp_factors[0]"]
    scene = presets.get(preset).with_values(values)
    sweeps, derivs, again, cpu = [], [], [], []
    for _ in range(repeat):
        t0 = time.perf_counter()
        problem = build_problem(scene, settings=Settings(threads=threads))
        result = sweep(scene, problem=problem, progress=False)
        t1, c1 = time.perf_counter(), time.process_time()
        sens = sensitivity(scene, params, result=result, problem=problem)
        t2, c2 = time.perf_counter(), time.process_time()
        sensitivity(scene, params, result=result, problem=problem)
        t3 = time.perf_counter()
        sweeps.append(t1 - t0)
        derivs.append(t2 - t1)
        cpu.append(c2 - c1)
        again.append(t3 - t2)
    s, d = statistics.median(sweeps), statistics.median(derivs)
    return {"sweep_s": s, "jacobian_s": d, "ratio": d / s, "outputs": len(sens.outputs),
            "cpu_s": statistics.median(cpu), "first_ratio": derivs[0] / sweeps[0],
            "flagged": sum(bool(f) for f in sens.flags), "rows": len(sens.flags),
            "again_s": statistics.median(again), "domain": result.domain}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--preset", default="glass-case1")
    parser.add_argument("--steps", type=int, default=50)
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--patch", type=int, nargs=2, metavar=("WARPS", "WEFTS"))
    parser.add_argument("--threads", type=int, default=0)
    parser.add_argument("--weave", metavar="PATTERN")
    args = parser.parse_args(argv)
    name = f"{args.preset} {args.weave}" if args.weave else args.preset
    for nr in (1, 15):
        m = measure(args.preset, nr, args.steps, args.repeat, args.patch, args.threads,
                    args.weave)
        print(f"{name} {m['domain']} NR={nr:2d}, {args.steps} increments: "
              f"sweep {1e3 * m['sweep_s']:7.1f} ms, "
              f"Jacobian of {m['outputs']} columns x {len(TEN)} parameters at {m['rows']} rows "
              f"{1e3 * m['jacobian_s']:7.1f} ms (CPU {1e3 * m['cpu_s']:7.1f} ms); "
              f"ratio {m['ratio']:.2f} "
              f"(central differences: 20 sweeps = {20 * m['sweep_s']:.2f} s); "
              f"{m['flagged']} flagged rows; again on the same problem "
              f"{1e3 * m['again_s']:7.1f} ms (ratio {m['again_s'] / m['sweep_s']:.2f}); "
              f"first repeat: ratio {m['first_ratio']:.2f}")


if __name__ == "__main__":
    main()
