"""What a study keeps of each variant's sweep: scalars at given loads and whole curves.

Scalars are evaluated exactly, not interpolated: every requested load P is put
in the variant's load path (``sweep(scene, loads=...)``: the path k·P_max/steps,
extended past P_max if P lies beyond), so its row is a converged state at P.

* ``<column>@<P>N``: the column at warp load P (e.g. ``du_warp_m@20N``);
* ``secant_stiffness_N_per_m@<P>N`` = P / Δu_warp(P), the warp's secant stiffness;
* ``tangent_stiffness_N_per_m@<P>N`` = 2h / (Δu_warp(P + h) − Δu_warp(P − h)),
  h = 10⁻³·|P|, the central difference over two loads added to the path
  (truncation O(h²), relative ~10⁻⁷; the solver's tolerance on Δu divided by h
  adds ~10⁻⁷ more);
* ``rest_crimp_warp``, ``rest_crimp_weft``: the crimps of the rest state
  (SweepResult.rest_crimp).

A load the sweep did not reach (it stopped early) leaves its scalars empty.
Curves: every row of the sweep, the load columns and the study's columns.
"""

from __future__ import annotations

import math

from woven_nlp.results.sweep_result import SweepResult
from woven_nlp.scene.schema import Scene
from .study_file import Outputs

#: Relative half-width of the tangent's central difference.
TANGENT_STEP = 1e-3
CURVE_HEAD = ("variant", "load_warp_N", "load_weft_N")


def _at(load: float) -> str:
    return f"@{load:g}N"


def scalar_names(spec: Outputs) -> list[str]:
    """The scalar output columns of a study, in the order of study.csv."""
    names = []
    for load in spec.at_load_N:
        names += [f"{c}{_at(load)}" for c in spec.columns]
        names += [f"{s}_stiffness_N_per_m{_at(load)}" for s in spec.stiffness]
    if spec.rest_crimp:
        names += ["rest_crimp_warp", "rest_crimp_weft"]
    return names


def _tangent_loads(load: float) -> tuple[float, float]:
    h = TANGENT_STEP * abs(load)
    return load - math.copysign(h, load), load + math.copysign(h, load)


def sweep_loads(scene: Scene, spec: Outputs) -> list[float]:
    """The variant's load path with every load the scalars are taken at, in path order."""
    steps, top = scene.load.steps, scene.load.warp_max_N
    loads = {k * top / steps for k in range(steps + 1)}
    for load in spec.at_load_N:
        loads.add(load)
        if "tangent" in spec.stiffness:
            loads.update(_tangent_loads(load))
    return sorted(loads, key=abs)


def scalars(result: SweepResult, spec: Outputs) -> dict[str, float | None]:
    """The scalar outputs of one variant's sweep (module docstring); None: not reached."""
    rows = {r["load_warp_N"]: r for r in result.rows}
    out: dict[str, float | None] = {}
    for load in spec.at_load_N:
        row = rows.get(load)
        for c in spec.columns:
            out[f"{c}{_at(load)}"] = None if row is None else float(row[c])
        for s in spec.stiffness:
            name = f"{s}_stiffness_N_per_m{_at(load)}"
            if s == "secant":
                out[name] = None if row is None else load / float(row["du_warp_m"])
            else:
                below, above = (rows.get(p) for p in _tangent_loads(load))
                out[name] = (None if below is None or above is None else
                             (above["load_warp_N"] - below["load_warp_N"])
                             / (above["du_warp_m"] - below["du_warp_m"]))
    if spec.rest_crimp:
        warp, weft = result.rest_crimp if result.rows else (None, None)
        out["rest_crimp_warp"], out["rest_crimp_weft"] = warp, weft
    return out


def curve_rows(variant: int, result: SweepResult, spec: Outputs) -> list[list]:
    """The variant's rows of curves.csv: variant, loads, then the study's columns."""
    return [[variant, r["load_warp_N"], r["load_weft_N"], *(r[c] for c in spec.columns)]
            for r in result.rows]
