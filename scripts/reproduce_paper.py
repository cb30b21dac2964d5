"""Every figure of Section 5 of Chaouachi, Rahali & Ganghoffer (2014), from the presets.

    python scripts/reproduce_paper.py [--out DIR] [--quick]

Writes ``fig5_1.png`` … ``fig5_7.png`` and one CSV per figure (long format:
one row per preset, contact model and load increment) to DIR (default
``paper-out``), and prints a summary of the measured figures quoted in
docs/paper-results.md.

* 5.1 compressive displacement d of the warp (Kawabata, Eq. 19) against P_wa;
* 5.2 Hertz contact area πab against P_wa;
* 5.3 reaction force N per crossing against P_wa;
* 5.4 flexural displacement Δu_f = Σ ℓ⁰(cos θ − cos θ⁰), 1R vs 15R (Eq. 12);
* 5.5 extensional displacement Δu_ex = Σ (ℓ − ℓ⁰) cos θ, with P·S/EA (straight yarn);
* 5.6 total displacement Δu_wa, 1R vs 15R, both Kawabata cases;
* 5.7 PET: force on the 200 mm × 50 mm sample (warp_count × P per yarn) against
  the relative elongation Δu/X⁰ in %; model only (the tensile tests of the
  paper's Ref. [45] are not available here).

Glass and carbon use the presets' load range, P_wa = 0 … 20 N per warp yarn
(the paper's range is not stated in the text); PET 0 … 5 N per warp yarn.
Full mode: the presets' 50 increments and 48 segments per half-wave (the
default 12 segments has a discretisation error of ~1e-3 of Δu, larger than
the 1R/15R difference); quick mode (a smoke test, too coarse for the 1R/15R
comparison): 6 increments, 12 segments.
"""

from __future__ import annotations

import argparse
import csv
import logging
import math
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import woven_nlp  # noqa: E402

log = logging.getLogger(__name__)

FABRICS = ("glass-case1", "glass-case2", "carbon-case1", "carbon-case2")
CONTACT_POINTS = (1, 15)
SETTINGS = {
    "full": {"load.steps": 50, "discretization.segments_per_half_wave": 48},
    "quick": {"load.steps": 6, "discretization.segments_per_half_wave": 12},
}
COLOURS = {"glass": "C0", "carbon": "C3", "pet": "C2"}
DPI = 100
MM, UM = 1e3, 1e6


def run_sweeps(quick: bool) -> dict:
    """All sweeps the figures need: {(preset, NR): SweepResult}."""
    settings = SETTINGS["quick" if quick else "full"]
    results = {}
    for name in FABRICS + ("pet",):
        for nr in CONTACT_POINTS:
            scene = woven_nlp.presets.get(name).with_values({**settings, "contact.points": nr})
            result = woven_nlp.sweep(scene, progress=False)
            if not result.complete:
                raise RuntimeError(f"{name}, NR = {nr}: {result.stopped}")
            results[name, nr] = result
    return results


def _style(name: str, nr: int) -> dict:
    colour = COLOURS[name.split("-")[0]]
    case2 = name.endswith("case2")
    return {"color": colour, "ls": "--" if nr == 1 else "-",
            "marker": "s" if case2 else None, "markevery": 0.1, "ms": 3.5,
            "mfc": "none", "lw": 1.2 if case2 else 1.8,
            "label": f"{name}, {nr}R"}


def _write_csv(path: Path, results: dict, keys, columns: dict) -> None:
    """Long-format CSV: preset, contact_points, then ``columns`` (name → f(result))."""
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["preset", "contact_points", *columns])
        for name, nr in keys:
            r = results[name, nr]
            values = [np.asarray(f(r), dtype=float) for f in columns.values()]
            for row in zip(*values):
                w.writerow([name, nr, *(repr(float(v)) for v in row)])


def _finish(fig, ax, out: Path, stem: str, title: str) -> Path:
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    path = out / f"{stem}.png"
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path


def _versus_load(results, out, stem, keys, quantity, scale, ylabel, title, column, extra=None):
    fig, ax = plt.subplots(figsize=(6.4, 4.4), constrained_layout=True)
    for key in keys:
        r = results[key]
        ax.plot(r["load_warp_N"], scale * r[column], **_style(*key))
    if extra:
        extra(ax)
    ax.set_xlabel("warp tension P_wa per yarn [N]")
    ax.set_ylabel(ylabel)
    _write_csv(out / f"{stem}.csv", results, keys,
               {"load_warp_N": lambda r: r["load_warp_N"], quantity: lambda r: r[column]})
    return _finish(fig, ax, out, stem, title)


def _one_r_vs_fifteen_r(results, out, stem, column, label, title, names):
    """Load against displacement for 1R and 15R, and their difference (µm)."""
    fig, (ax, ax_d) = plt.subplots(1, 2, figsize=(10, 4.2), constrained_layout=True)
    keys = [(n, nr) for n in names for nr in CONTACT_POINTS]
    for key in keys:
        r = results[key]
        ax.plot(MM * r[column], r["load_warp_N"], **_style(*key))
    for name in names:
        r1, r15 = results[name, 1], results[name, 15]
        style = _style(name, 15)
        style["label"] = f"{name}: 1R − 15R"
        ax_d.plot(r1["load_warp_N"], UM * (r1[column] - r15[column]), **style)
    ax.set_xlabel(f"{label} of one warp yarn [mm]")
    ax.set_ylabel("warp tension P_wa per yarn [N]")
    ax_d.axhline(0.0, color="k", lw=0.6)
    ax_d.set_xlabel("warp tension P_wa per yarn [N]")
    ax_d.set_ylabel(f"{label}: 1R − 15R [µm]")
    ax_d.grid(alpha=0.3)
    ax_d.legend(fontsize=7)
    ax_d.set_title("difference (positive: 1R softer)", fontsize=10)
    _write_csv(out / f"{stem}.csv", results, keys,
               {"load_warp_N": lambda r: r["load_warp_N"], column: lambda r: r[column]})
    return _finish(fig, ax, out, stem, title)


def figure_5_1(results, out):
    keys = [(n, 15) for n in FABRICS]

    def kawabata_limit(ax):
        c = woven_nlp.presets.get("glass-case1").warp.kawabata_C_m
        ax.axhline(UM * c, color="k", lw=0.6, ls=":", label="Kawabata limit C")
    return _versus_load(results, out, "fig5_1", keys, "compression_warp_m", UM,
                        "compressive displacement d of the warp [µm]",
                        "Fig. 5.1  Compression vs load (Kawabata, Eq. 19), 15R",
                        "compression_warp_m", kawabata_limit)


def figure_5_2(results, out):
    keys = [(n, 15) for n in FABRICS]
    return _versus_load(results, out, "fig5_2", keys, "contact_area_m2", 1e6,
                        "contact area πab [mm²]",
                        "Fig. 5.2  Hertz contact area vs load, 15R (C = 0.3e-6 m)",
                        "contact_area_m2")


def figure_5_3(results, out):
    keys = [(n, nr) for n in FABRICS for nr in CONTACT_POINTS]
    return _versus_load(results, out, "fig5_3", keys, "reaction_N", 1.0,
                        "reaction force N per crossing [N]",
                        "Fig. 5.3  Reaction force vs load", "reaction_N")


def figure_5_4(results, out):
    return _one_r_vs_fifteen_r(results, out, "fig5_4", "du_warp_flex_m",
                               "flexural displacement Δu_f",
                               "Fig. 5.4  Flexural displacement, 1R vs 15R",
                               ("glass-case1", "carbon-case1"))


def figure_5_5(results, out):
    keys = [(n, nr) for n in FABRICS for nr in CONTACT_POINTS]
    fig, ax = plt.subplots(figsize=(6.4, 4.4), constrained_layout=True)
    for key in keys:
        r = results[key]
        ax.plot(r["load_warp_N"], MM * r["du_warp_ext_m"], **_style(*key))
    for name in ("glass-case1", "carbon-case1"):
        r = results[name, 15]
        p = r["load_warp_N"]
        ax.plot(p, MM * p * _straight_yarn_compliance(r), color="k", lw=0.8, ls=":",
                label=f"P·S/EA ({name.split('-')[0]}, straight yarn)")
    ax.set_xlabel("warp tension P_wa per yarn [N]")
    ax.set_ylabel("extensional displacement Δu_ex of one warp [mm]")
    _write_csv(out / "fig5_5.csv", results, keys,
               {"load_warp_N": lambda r: r["load_warp_N"],
                "du_warp_ext_m": lambda r: r["du_warp_ext_m"],
                "straight_yarn_m": lambda r: r["load_warp_N"] * _straight_yarn_compliance(r)})
    return _finish(fig, ax, out, "fig5_5",
                   "Fig. 5.5  Extensional displacement, both Kawabata cases, 1R and 15R")


def figure_5_6(results, out):
    return _one_r_vs_fifteen_r(results, out, "fig5_6", "du_warp_m",
                               "total displacement Δu_wa",
                               "Fig. 5.6  Total displacement, 1R vs 15R, both Kawabata cases",
                               FABRICS)


def figure_5_7(results, out):
    keys = [("pet", nr) for nr in CONTACT_POINTS]
    width = woven_nlp.presets.get("pet").weave.warp_count

    fig, ax = plt.subplots(figsize=(6.4, 4.4), constrained_layout=True)
    for key in keys:
        r = results[key]
        style = _style(*key)
        style["label"] = f"model, {key[1]}R ({width} warps × P)"
        ax.plot(100 * r["strain_warp"], width * r["load_warp_N"], **style)
    ax.set_xlabel("relative elongation along the warp [%]")
    ax.set_ylabel("tensile force on the 200 mm × 50 mm sample [N]")
    ax.text(0.02, 0.97, "model only: the tensile tests of the paper's\n"
            "Ref. [45] are not available here", transform=ax.transAxes, va="top",
            fontsize=8)
    _write_csv(out / "fig5_7.csv", results, keys,
               {"load_warp_N": lambda r: r["load_warp_N"],
                "force_sample_N": lambda r: width * r["load_warp_N"],
                "elongation_percent": lambda r: 100 * r["strain_warp"]})
    return _finish(fig, ax, out, "fig5_7", "Fig. 5.7  PET fabric, tensile force vs elongation")


FIGURES = (figure_5_1, figure_5_2, figure_5_3, figure_5_4, figure_5_5, figure_5_6, figure_5_7)


def _straight_yarn_compliance(r) -> float:
    """S/EA of a whole warp [m/N]: the small-strain limit of Δu_ex/P for a straight yarn (Eq. 12)."""
    sc = r.scene
    ea = sc.warp.tensile_modulus_Pa * math.pi * sc.warp.diameter_m**2 / 4
    return sc.weave.weft_count * r.arc_lengths_m[0] / ea


def summary(results) -> list[str]:
    """The measured figures quoted in docs/paper-results.md."""
    lines = []
    for name in FABRICS + ("pet",):
        for nr in CONTACT_POINTS:
            r = results[name, nr]
            p = r["load_warp_N"]
            lines.append(
                f"{name:13s} {nr:2d}R  P_max {p[-1]:5.1f} N: du {MM * r['du_warp_m'][-1]:.4f} mm "
                f"(flex {MM * r['du_warp_flex_m'][-1]:.4f}, ext {MM * r['du_warp_ext_m'][-1]:.4f}), "
                f"N {r['reaction_N'][0]:.3f} -> {r['reaction_N'][-1]:.3f} N, "
                f"area {1e6 * r['contact_area_m2'][0]:.4f} -> {1e6 * r['contact_area_m2'][-1]:.4f} mm2, "
                f"2a x 2b {2 * MM * r['contact_a_m'][-1]:.3f} x {2 * MM * r['contact_b_m'][-1]:.3f} mm, "
                f"d/C {r['compression_warp_m'][0] / r.scene.warp.kawabata_C_m:.5f} -> "
                f"{r['compression_warp_m'][-1] / r.scene.warp.kawabata_C_m:.5f}, "
                f"rest crimp {100 * r.rest_crimp[0]:.2f} % / {100 * r.rest_crimp[1]:.2f} %")
    for name in FABRICS:
        r1, r15 = results[name, 1], results[name, 15]
        rel = (r1["du_warp_m"][1:] - r15["du_warp_m"][1:]) / r15["du_warp_m"][1:]
        k = int(np.argmax(np.abs(rel)))
        lines.append(f"{name:13s} (du_1R - du_15R)/du_15R: max {100 * rel[k]:+.3f} % at "
                     f"{r15['load_warp_N'][k + 1]:.1f} N, {100 * rel[-1]:+.3f} % at P_max; "
                     f"N_1R/N_15R at P_max {r1['reaction_N'][-1] / r15['reaction_N'][-1]:.4f}; "
                     f"stored energy change 1R {r1.total_energy_J[-1] - r1.total_energy_J[0]:.4f} J, "
                     f"15R {r15.total_energy_J[-1] - r15.total_energy_J[0]:.4f} J")
        p, e = r15["load_warp_N"], r15["du_warp_ext_m"]
        fit = np.polyval(np.polyfit(p, e, 1), p)
        slopes = np.diff(e) / np.diff(p)
        lines.append(f"{name:13s} 15R du_ext: max deviation from a straight-line fit "
                     f"{100 * np.max(np.abs(fit - e)) / (e[-1] - e[0]):.3f} % of its range; "
                     f"tangent slope {slopes[0]:.4e} -> {slopes[-1]:.4e} m/N, "
                     f"S/EA {_straight_yarn_compliance(r15):.4e} m/N")
    r = results["pet", 15]
    width = r.scene.weave.warp_count
    lines.append(f"pet 15R: {width} warps; force on the sample {width * r['load_warp_N'][-1]:.0f} N "
                 f"at {100 * r['strain_warp'][-1]:.3f} % elongation; secant stiffness "
                 f"{width * r['load_warp_N'][-1] / (100 * r['strain_warp'][-1]):.1f} N per %")
    return lines


def _max_rel(a, b) -> float:
    """max |b/a − 1| over the loaded increments (row 0 is the rest state)."""
    return float(np.max(np.abs(b[1:] / a[1:] - 1.0)))


def checks(results, quick: bool) -> list[str]:
    """Case-to-case changes, and (full mode) K alone and the NR = 7/15/31 convergence."""
    lines = []
    cols = ("reaction_N", "contact_area_m2", "du_warp_ext_m", "du_warp_m")
    for family in ("glass", "carbon"):
        r1, r2 = results[f"{family}-case1", 15], results[f"{family}-case2", 15]
        lines.append(f"{family} 15R, case1 -> case2 (K, E_T, nu as Table 1), max relative change: "
                     + ", ".join(f"{c} {_max_rel(r1[c], r2[c]):.2e}" for c in cols))
    if quick:
        return lines
    settings = SETTINGS["full"]
    for family in ("glass", "carbon"):
        base = results[f"{family}-case1", 15]
        k = woven_nlp.presets.get(f"{family}-case2").warp.kawabata_K_m_per_N
        scene = base.scene.with_values({"warp.kawabata_K_m_per_N": k,
                                        "weft.kawabata_K_m_per_N": k})
        only_k = woven_nlp.sweep(scene, progress=False)
        lines.append(f"{family} 15R, case1 with case2's K only, max relative change: "
                     + ", ".join(f"{c} {_max_rel(base[c], only_k[c]):.2e}" for c in cols))
        by_nr = {15: base}
        for nr in (7, 31):
            scene = woven_nlp.presets.get(f"{family}-case1").with_values(
                {**settings, "contact.points": nr})
            by_nr[nr] = woven_nlp.sweep(scene, progress=False)
        lines.append(f"{family}-case1 NR convergence, max relative change 7->15 / 15->31: "
                     + ", ".join(f"{c} {_max_rel(by_nr[15][c], by_nr[7][c]):.2e} / "
                                 f"{_max_rel(by_nr[15][c], by_nr[31][c]):.2e}" for c in cols))
    return lines


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="paper-out", help="output folder (default paper-out)")
    parser.add_argument("--quick", action="store_true",
                        help="6 increments, 12 segments (smoke test)")
    args = parser.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    results = run_sweeps(args.quick)
    t1 = time.perf_counter()
    paths = [figure(results, out) for figure in FIGURES]
    t2 = time.perf_counter()
    print("\n".join(summary(results) + checks(results, args.quick)))
    print(f"{len(results)} sweeps in {t1 - t0:.1f} s, {len(paths)} figures in {t2 - t1:.1f} s; "
          f"written to {out}/ ({'quick' if args.quick else 'full'} settings: "
          f"{SETTINGS['quick' if args.quick else 'full']})")
    return 0


if __name__ == "__main__":
    logging.basicConfig(level=logging.ERROR)
    raise SystemExit(main())
