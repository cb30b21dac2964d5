"""The in-plane shear sweep against the tension sweep of the same scene: glass-case1 with
μ = 0.3, its 50 load steps, then 20 shear steps to 15°, at NR = 1 and 15, each swept five
times on one built problem (medians printed).

    python scripts/bench_shear.py
"""

import statistics
import time

import woven_nlp
from woven_nlp.loading.shear_sweep import shear_sweep

REPEAT = 5


def main() -> None:
    for points in (1, 15):
        scene = woven_nlp.presets.get("glass-case1").with_values({
            "contact.points": points, "contact.friction_coefficient": 0.3,
            "load.shear_angle_max_deg": 15.0, "load.shear_steps": 20})
        problem = woven_nlp.build_problem(scene)
        tension, shear = [], []
        for _ in range(REPEAT):
            t0 = time.perf_counter()
            woven_nlp.sweep(scene, problem=problem)
            t1 = time.perf_counter()
            result = shear_sweep(scene, problem=problem)
            tension.append(t1 - t0)
            shear.append(time.perf_counter() - t1)
        print(f"NR = {points:2d}: tension sweep {statistics.median(tension):.3f} s, shear sweep "
              f"{statistics.median(shear):.3f} s (medians of {REPEAT}), "
              f"complete={result.complete}")


if __name__ == "__main__":
    main()
