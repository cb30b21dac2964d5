"""Which yarn property controls the warp strain? Normalised sensitivities for glass-case1 and pet.

    python scripts/sensitivity_study.py [--steps K] [--out DIR]

For each preset (NR = 15, compression on, uniaxial) one sweep gives, by the KKT
sensitivities of woven_nlp.sensitivity, d ln(strain_warp)/d ln p for the
fourteen yarn constants (warp and weft D, E_L, B, E_T, ν, C, K) at a quarter,
half and all of the preset's maximum load. Prints the ranking and writes one
bar chart per preset (DIR/sensitivity-study-<preset>.png).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from woven_nlp.scene import presets
from woven_nlp.present.plotting import plot_parameter_ranking
from woven_nlp.derivatives.sensitivities import sensitivity

YARN = ("diameter_m", "tensile_modulus_Pa", "bending_stiffness_Nm2", "transverse_modulus_Pa",
        "poisson_ratio", "kawabata_C_m", "kawabata_K_m_per_N")
PARAMS = [f"{t}.{k}" for t in ("warp", "weft") for k in YARN]
FRACTIONS = (0.25, 0.5, 1.0)


def study(name: str, steps: int) -> tuple[dict, object]:
    """{"P = x N": {param: d ln strain_warp / d ln p}} at the three loads, and the result."""
    scene = presets.get(name).with_values({"load.steps": steps})
    sens = sensitivity(scene, PARAMS, ["strain_warp"])
    ranking = {}
    for f in FRACTIONS:
        row = round(f * steps)
        load = sens.loads[row]
        ranking[f"P = {load:.3g} N"] = {
            p: float(sens.normalised("strain_warp", p)[row]) for p in PARAMS}
        if sens.flags[row]:
            ranking[f"P = {load:.3g} N"]["_flags"] = ";".join(sens.flags[row])
    return ranking, sens


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=40, help="load increments (multiple of 4)")
    parser.add_argument("--presets", nargs="+", default=["glass-case1", "pet"])
    parser.add_argument("--out", default="docs/img", help="folder of the bar charts")
    args = parser.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    for name in args.presets:
        ranking, sens = study(name, args.steps)
        print(f"\n{name}: d ln(strain_warp) / d ln p  (sweep {sens.seconds_sweep:.2f} s, "
              f"derivatives {sens.seconds_derivatives:.2f} s)")
        for label, values in ranking.items():
            flags = values.pop("_flags", "")
            order = sorted(values, key=lambda p: -abs(values[p]))
            print(f"  {label}:" + (f"  [flags: {flags}]" if flags else ""))
            for p in order:
                print(f"    {p:28s} {values[p]:+.4f}")
        fig = plot_parameter_ranking(ranking, title=f"{name}: influence on the warp strain")
        path = out / f"sensitivity-study-{name}.png"
        fig.savefig(path, dpi=110)
        print(f"  wrote {path}")


if __name__ == "__main__":
    main()
