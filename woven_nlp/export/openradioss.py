r"""The OpenRadioss starter block of the fabric: ``/MAT/LAW158`` and its ``/FUNCT`` curves.

``fabric.rad`` is a block to include in a starter deck whose units are kg, m, s
(N, Pa); it holds material :data:`MAT_ID` (LAW158, FABR_NL) with its calibrated
parameters (:mod:`woven_nlp.export.law158_fit`) and three functions:

- :data:`FUNCT_WARP` (fct_ID1): the warp fibre stress [Pa] against the fibre
  elongation D − D⁰ (:mod:`woven_nlp.export.law158`), the fitted piecewise-linear
  function, every slope strictly positive;
- :data:`FUNCT_WEFT` (fct_ID2): the same for the weft;
- :data:`FUNCT_SHEAR` (fct_ID3): the shear stress [Pa] against the shear angle
  [deg], the user's measured curve (``--shear-data``), as LAW158 requires it.

Fixed columns as the starter reads them (the radioss2023 format of the material):
real fields of 20 characters, integer fields of 10, a function's points two
fields of 20 per line. The misfit of the fit per curve of the map, its IDs, units
and the thickness are in the comments.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .biaxial import BiaxialMap
from .law158_fit import Calibration
from .shear import ShearCurve, require

MAT_ID = 1
FUNCT_WARP, FUNCT_WEFT, FUNCT_SHEAR = 1001, 1002, 1003


def real20(x: float) -> str:
    x = float(x)
    if not np.isfinite(x):
        raise ValueError(f"{x!r} cannot be written to a deck")
    text = f"{x:.13g}"
    if not set(text) & set(".e"):
        text += "."  # a real field reads as a real
    return f"{text:>20}"


def _funct(fid: int, title: str, x, y) -> list[str]:
    x, y = np.asarray(x, float), np.asarray(y, float)
    if np.any(np.diff(x) <= 0) or np.any(np.diff(y) <= 0):
        raise ValueError(f"/FUNCT/{fid}: LAW158 takes increasing abscissae and a strictly "
                         "positive slope")
    return [f"/FUNCT/{fid}", title[:100], "#                  X                   Y"] + [
        real20(a) + real20(b) for a, b in zip(x, y)]


def rad_text(fabric: BiaxialMap, cal: Calibration, shear: ShearCurve | None,
             density_kg_m3: float = 0.0) -> str:
    """The text of ``fabric.rad`` (module docstring)."""
    shear = require(shear, "OpenRadioss's /MAT/LAW158", "fct_ID3")
    law, sc = cal.law, fabric.scene
    lines = [
        "#RADIOSS STARTER",
        f"# woven_nlp export of the scene {sc.name!r}: LAW158 (FABR_NL) calibrated to its "
        "biaxial map",
        "# units: kg, m, s (forces N, stresses Pa): include in a deck of these units",
        f"# thickness t = {fabric.thickness_m!r} m (stress = force per unit width / t; give the "
        "same t to the shell property)",
        f"# warp = direction 1, weft = direction 2; map {len(fabric.strains)} x "
        f"{len(fabric.strains)} strains over [0, {fabric.strain_max!r}] (biaxial-map.csv)",
        f"# ids: /MAT/LAW158/{MAT_ID}; /FUNCT/{FUNCT_WARP} warp fibre, /FUNCT/{FUNCT_WEFT} "
        f"weft fibre, /FUNCT/{FUNCT_SHEAR} shear ({shear.source})",
        f"# density RHO_I = {density_kg_m3!r} kg/m^3" + (
            "" if density_kg_m3 > 0 else ": not given (--density-kg-m3); the starter needs "
            "RHO_I > 0: set it before a run"),
        f"# fit: {cal.evaluations} evaluations, rms {cal.rms:.4g} of the largest map stress "
        f"{cal.stress_scale_Pa:.6g} Pa; misfit per curve (max |law - map|):",
    ] + [f"#   {name}: {err:.10g} Pa ({rel:.3%} of the curve's largest)"
         for name, err, rel in cal.misfit] + [
        f"/MAT/LAW158/{MAT_ID}",
        f"{sc.name} woven_nlp LAW158"[:100],
        "#              RHO_I",
        real20(density_kg_m3),
        "#                 S1                  S2                FLEX               FLEX1"
        "               FLEX2",
        "".join(real20(v) for v in (law.s1, law.s2, law.flex_Pa, law.flex1_Pa, law.flex2_Pa)),
        "#        ZERO_STRESS           sensor_ID",
        real20(0.0) + " " * 10 + f"{0:10d}",
        "#  FCT_ID1                       Fscale1",
        f"{FUNCT_WARP:10d}" + " " * 10 + real20(1.0),
        "#  FCT_ID2                       Fscale2",
        f"{FUNCT_WEFT:10d}" + " " * 10 + real20(1.0),
        "#  FCT_ID3                       Fscale3",
        f"{FUNCT_SHEAR:10d}" + " " * 10 + real20(1.0),
        "#  FCT_ID4   FCT_ID5",
        f"{0:10d}{0:10d}",
    ]
    lines += _funct(FUNCT_WARP, "warp fibre stress [Pa] against fibre elongation", *law.f1)
    lines += _funct(FUNCT_WEFT, "weft fibre stress [Pa] against fibre elongation", *law.f2)
    lines += _funct(FUNCT_SHEAR, "shear stress [Pa] against shear angle [deg]",
                    shear.angle_deg, shear.stress_Pa)
    return "\n".join(lines + [""])


def write_rad(path: str | Path, fabric: BiaxialMap, cal: Calibration,
              shear: ShearCurve | None, density_kg_m3: float = 0.0) -> None:
    Path(path).write_text(rad_text(fabric, cal, shear, density_kg_m3), encoding="utf-8")
