r"""The in-plane shear curve of a fabric as the user measured it (``--shear-data CSV``),
and the measures the crash codes take it in (the model's own curve: :mod:`.shear_model`).

The file has exactly two columns, ``shear_angle_deg`` (γ, the change of the angle
between warp and weft from 90°, in degrees) and ``shear_stress_Pa`` (τ, the
shear stress work-conjugate to γ per unit reference volume: a picture-frame or
bias-extension test's shear torque per unit area C_s = F_sh·cos γ, F_sh its normalised
shear force, divided by the thickness), one header line, plain numbers; γ strictly increasing from 0 ≤ γ < 90°
and τ strictly increasing (OpenRadioss's LAW158 takes a curve of strictly
positive slope only). No shear curve is ever made up: a law that needs one and
has none is refused (:func:`require`).

The crash codes take it as (docs/guides/export.md):

- LAW158 (``FCT_ID3``): τ against γ in degrees, as given;
- LS-DYNA ``SXY`` and ``LCAB``: the 2nd Piola–Kirchhoff shear stress against the
  Green shear strain. With unit fibre directions a₀ ⊥ b₀ turned to an angle
  90° − γ, C_ab = a·b = sin γ, so the engineering Green shear strain is
  2E_ab = sin γ, and equal powers per reference volume, τ γ̇ = S_ab · d(2E_ab)/dt =
  S_ab cos γ γ̇, give S_ab = τ / cos γ.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from woven_nlp.fitting.fit_data import DataError

COLUMNS = ("shear_angle_deg", "shear_stress_Pa")


@dataclass(frozen=True)
class ShearCurve:
    """A shear curve in both the measures the codes take: γ [deg] and τ [Pa] (LAW158),
    the engineering Green shear strain 2E_ab and the 2nd Piola–Kirchhoff shear stress
    S_ab [Pa] (LS-DYNA); ``source`` says where it comes from, ``tau_from`` and ``pk2_from``
    how each pair was obtained, ``notes`` are further comment lines for the deck."""

    angle_deg: np.ndarray
    stress_Pa: np.ndarray
    green_strain: np.ndarray
    pk2_stress_Pa: np.ndarray
    source: str
    tau_from: str
    pk2_from: str
    notes: tuple[str, ...] = ()


def measured(angle_deg, stress_Pa, source: str, notes: tuple[str, ...] = ()) -> ShearCurve:
    """A curve given as (γ, τ) at unit fibre stretches: 2E_ab = sin γ, S_ab = τ / cos γ."""
    angle, tau = np.asarray(angle_deg, float), np.asarray(stress_Pa, float)
    gamma = np.radians(angle)
    return ShearCurve(angle, tau, np.sin(gamma), tau / np.cos(gamma), source, "as given",
                      "S_ab = tau / cos(gamma) against 2E_ab = sin(gamma)", notes)


def read_shear(path: str | Path) -> ShearCurve:
    """The curve of ``path``; DataError naming the file and what is wrong."""
    path = Path(path)
    name = f"--shear-data {path}"
    try:
        with path.open(newline="", encoding="utf-8") as fh:
            table = [r for r in csv.reader(fh, strict=True) if r]
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise DataError(f"{name}: cannot be read ({exc})") from exc
    if not table or tuple(c.strip() for c in table[0]) != COLUMNS:
        got = ",".join(table[0]) if table else "an empty file"
        raise DataError(f"{name}: the columns must be {','.join(COLUMNS)} (got {got})")
    rows = []
    for n, cells in enumerate(table[1:], start=2):
        if len(cells) != 2:
            raise DataError(f"{name}:{n}: {len(cells)} cells, the header has 2")
        try:
            values = [float(c) for c in cells]
        except ValueError:
            raise DataError(f"{name}:{n}: {cells!r} are not two numbers") from None
        if not all(math.isfinite(v) for v in values):
            raise DataError(f"{name}:{n}: {cells!r} are not finite numbers")
        rows.append(values)
    if len(rows) < 2:
        raise DataError(f"{name}: at least two rows are needed (got {len(rows)})")
    angle, stress = np.array(rows).T
    if angle[0] < 0 or angle[-1] >= 90:
        raise DataError(f"{name}: shear_angle_deg must lie in [0, 90) (got {angle[0]:g} to "
                        f"{angle[-1]:g})")
    for what, col in (("shear_angle_deg", angle), ("shear_stress_Pa", stress)):
        bad = np.flatnonzero(np.diff(col) <= 0)
        if bad.size:
            raise DataError(f"{name}:{bad[0] + 3}: {what} must increase strictly from row to "
                            f"row (LAW158 takes a shear curve of positive slope only)")
    return measured(angle, stress, str(path))


def require(shear: ShearCurve | None, law: str, field: str) -> ShearCurve:
    """The shear curve, or the one-line refusal of a law that needs it."""
    if shear is None:
        raise DataError(f"{law} needs a shear curve ({field}) and none is made up: give "
                        "contact.friction_coefficient (μ) for the model's shear sweep, or a "
                        f"measured curve with --shear-data CSV (columns {','.join(COLUMNS)})")
    return shear
