"""Shear at several pretensions: one shear sweep per warp tension P (``load.warp_max_N``,
the weft at α·P), one curve of the normalised shear force against γ per tension, and the
tension–shear coupling (docs/model.md §14)

    C_s(P; γ_n)/C_s(0; γ_n),

row by row on the shear path (every tension has the same γ_n = n·γ_max/n_γ); the rest curve
P = 0 is always swept, the reference of the ratio. Below locking the ratio is
(N·a·𝓔 at P)/(N·a·𝓔 at rest) of the crossing. One built problem serves every tension
(``rebind``): the tension changes no topology.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from woven_nlp.scene.errors import SceneError
from woven_nlp.results.sweep_result import SweepResult
from woven_nlp.scene.schema import Scene
from woven_nlp.loading.shear_sweep import (build_shear_problem, check_shear_scene, shear_sweep,
    tension_part)

#: The columns of shear-pretensions.csv (docs/guides/results.md), one row per shear row.
PRETENSION_COLUMNS = ("load_warp_N", "load_weft_N", "shear_angle_deg", "shear_force_N_per_m",
                      "shear_torque_area_N_per_m", "shear_torque_friction_N_per_m",
                      "friction_torque_Nm", "reaction_N", "contact_major_m",
                      "contact_minor_m", "lock_angle_deg", "shear_coupling_ratio", "validity")


def check_tensions(tensions_N) -> tuple[float, ...]:
    """The tensions as sorted floats with the rest P = 0 among them; SceneError (naming
    load.warp_max_N) for none, a negative, repeated or non-finite one."""
    values = [float(v) for v in tensions_N]
    if not values:
        raise SceneError("load.warp_max_N: give one or more pretensions")
    bad = [v for v in values if not (math.isfinite(v) and v >= 0.0)]
    if bad:
        raise SceneError(f"load.warp_max_N: a pretension must be a finite tension >= 0 N, "
                         f"got {bad[0]!r}")
    if len(set(values)) != len(values):
        raise SceneError("load.warp_max_N: a pretension is given twice")
    return tuple(sorted(set(values) | {0.0}))


@dataclass
class Pretensions:
    """The shear sweeps of one scene at each warp tension (rest first)."""

    scene: Scene
    tensions_N: tuple[float, ...]
    results: list[SweepResult]

    def shear_rows(self, k: int) -> list[dict]:
        """The rows of the shear path of the k-th sweep (its tension rows left out)."""
        r = self.results[k]
        return r.rows[len(tension_part(r).rows):]

    def coupling_ratio(self, k: int) -> np.ndarray:
        """C_s(P_k; γ_n)/C_s(0; γ_n) on the k-th sweep's shear rows (NaN where the rest
        sweep has no row n, or a zero torque there)."""
        rest = self.shear_rows(0)
        out = []
        for n, row in enumerate(self.shear_rows(k)):
            ref = rest[n] if n < len(rest) else None
            ok = (ref is not None and ref["shear_angle_deg"] == row["shear_angle_deg"]
                  and ref["shear_torque_area_N_per_m"] != 0.0)
            out.append(row["shear_torque_area_N_per_m"] / ref["shear_torque_area_N_per_m"]
                       if ok else math.nan)
        return np.array(out)

    def rows(self) -> list[dict]:
        """Every sweep's shear rows with the PRETENSION_COLUMNS, tension by tension."""
        out = []
        for k in range(len(self.results)):
            for row, ratio in zip(self.shear_rows(k), self.coupling_ratio(k)):
                out.append({c: row[c] for c in PRETENSION_COLUMNS if c in row}
                           | {"shear_coupling_ratio": float(ratio)})
        return out

    def to_csv(self, path: str | Path) -> None:
        """shear-pretensions.csv: a header line, then the rows (numbers by repr)."""
        with open(path, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(PRETENSION_COLUMNS)
            for row in self.rows():
                w.writerow([row[c] if c == "validity" else repr(float(row[c]))
                            for c in PRETENSION_COLUMNS])

    @property
    def stopped(self) -> list[str]:
        """'P = … N: why' of each sweep that stopped early."""
        return [f"P = {p:g} N: {r.stopped}" for p, r in zip(self.tensions_N, self.results)
                if not r.complete]


def pretension_sweeps(scene: Scene, tensions_N, *, problem=None, tol=None) -> Pretensions:
    """The scene's shear sweep at each warp tension of ``tensions_N`` and at rest
    (module docstring); the other keys as the scene has them."""
    check_shear_scene(scene)
    tensions = check_tensions(tensions_N)
    options = {} if tol is None else {"tol": tol}
    problem = problem or build_shear_problem(scene, **options)
    results = []
    for p in tensions:
        variant = scene.with_values({"load.warp_max_N": p})
        problem.rebind(variant)
        result = shear_sweep(variant, problem=problem, progress=False, **options)
        result.raise_if_interrupted()
        results.append(result)
    return Pretensions(scene, tensions, results)
