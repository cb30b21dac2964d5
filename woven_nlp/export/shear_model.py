r"""The export's shear curve from the model's own in-plane shear (docs/model.md §14).

When the scene gives the friction coefficient μ (``contact.friction_coefficient``) and no
measured curve is given (``--shear-data`` wins), the export runs the model's shear sweep
(:func:`woven_nlp.loading.shear_sweep.shear_sweep`) at the state it intends:

- the load-free fabric by default: ``load.warp_max_N = 0``, pure shear from rest, the
  curve a macro law's shear input usually is (a picture-frame test without pretension);
  with ``pretension_N`` = P > 0 both families are first pulled to P per yarn
  (``load.biaxial_ratio = 1``, in the scene's ``load.steps``), then sheared at it;
- γ from 0 to γ_max, the magnitude of ``load.shear_angle_max_deg``, in ``load.shear_steps``
  steps, the options overriding them, else :data:`DEFAULT_ANGLE_MAX_DEG` in steps of
  :data:`DEFAULT_STEP_DEG`; no return branch, no test reduction (``[shear_test]`` unset).

From [load] only the shear keys are read, as the biaxial map chooses its own loads. Of the
sweep's rows the curve takes the last tension row (γ = 0, where the shear starts, C_s = 0)
and every shear row, each measure from the sweep's own column divided by the stated
thickness t::

    LAW158 (fct_ID3):      γ = shear_angle_deg,  τ = C_s / t = shear_torque_area_N_per_m / t
    LS-DYNA (SXY, LCAB):   2E_ab = 2·green_xy = λ_wa λ_we sin γ,
                           S_ab = pk2_xy_N_per_m / t = C_s / (λ_wa λ_we cos γ t)

(C_s the shear torque per unit reference area, work-conjugate to γ; at the load-free state
λ = 1, so these are the measured curve's S = τ/cos γ, 2E = sin γ). A shear path that stops
before γ_max (the locking angle with laterally rigid sections, a lost Hertz ellipse,
jamming) is refused naming where, never extrapolated; so is a curve that does not increase
strictly (:func:`check_increasing`), which neither law takes: nothing is dropped or altered.
The model's friction is rigid-plastic; both crash laws take the curve as a nonlinear
elastic one, so what the model dissipates they return on unloading (said in the deck).
"""

from __future__ import annotations

import math
import time

import numpy as np

from woven_nlp.scene.errors import SceneError
from woven_nlp.scene.schema import Scene
from .shear import ShearCurve

DEFAULT_ANGLE_MAX_DEG = 25.0
DEFAULT_STEP_DEG = 2.5
#: The options that set the export's shear path (for the messages).
ANGLE_OPTION, STEPS_OPTION, TENSION_OPTION = ("--shear-angle-max-deg", "--shear-steps",
                                              "--shear-tension-N")
_TEST_KEYS = ("thickness_m", "frame_side_m", "frame_fabric_side_m", "bias_length_m",
              "bias_width_m")


def wanted(scene: Scene) -> bool:
    """Whether the scene gives what the model's shear sweep needs (μ)."""
    return scene.contact.friction_coefficient is not None


def shear_scene(scene: Scene, angle_max_deg: float | None = None, steps: int | None = None,
                pretension_N: float = 0.0) -> Scene:
    """The scene of the export's shear sweep (module docstring); SceneError naming the
    option or key for a bad value."""
    if not wanted(scene):
        raise SceneError("contact.friction_coefficient is not set: the model's shear curve "
                         "needs μ (or give a measured one with --shear-data)")
    if angle_max_deg is not None:
        if not (math.isfinite(angle_max_deg) and 0.0 < angle_max_deg < 90.0):
            raise SceneError(f"{ANGLE_OPTION} must lie in (0, 90) degrees (got "
                             f"{angle_max_deg!r})")
        angle = angle_max_deg
    elif scene.load.shear_angle_max_deg:
        angle = abs(scene.load.shear_angle_max_deg)
        steps = scene.load.shear_steps if steps is None else steps
    else:
        angle = DEFAULT_ANGLE_MAX_DEG
    if steps is None:
        steps = max(1, math.ceil(angle / DEFAULT_STEP_DEG - 1e-9))
    if isinstance(steps, bool) or not isinstance(steps, int) or steps < 1:
        raise SceneError(f"{STEPS_OPTION} must be a whole number >= 1 (got {steps!r})")
    if not (math.isfinite(pretension_N) and pretension_N >= 0.0):
        raise SceneError(f"{TENSION_OPTION} must be a tension >= 0 N (got {pretension_N!r})")
    values = {"load.warp_max_N": float(pretension_N),
              "load.biaxial_ratio": 1.0 if pretension_N > 0 else 0.0,
              "load.steps": scene.load.steps if pretension_N > 0 else 1,
              "load.shear_angle_max_deg": float(angle), "load.shear_steps": steps,
              "load.shear_return": False}
    values |= {f"shear_test.{k}": None for k in _TEST_KEYS}
    return scene.with_values(values)


def _lateral_text(scene: Scene) -> str:
    if scene.warp.lateral_C_m is None and scene.weft.lateral_C_m is None:
        return "none (laterally rigid sections)"
    return "; ".join(f"{f} C_lat = {getattr(scene, f).lateral_C_m!r} m, K_lat = "
                     f"{getattr(scene, f).lateral_K_m_per_N!r} m/N" for f in ("warp", "weft")
                     if getattr(scene, f).lateral_C_m is not None)


def curve_from_rows(rows: list[dict], scene: Scene, thickness_m: float) -> ShearCurve:
    """The curve of a complete shear sweep's rows (module docstring)."""
    first = next(k for k, r in enumerate(rows) if r["shear_angle_deg"] != 0.0)
    used = rows[first - 1:]
    col = {c: np.array([r[c] for r in used], float)
           for c in ("shear_angle_deg", "shear_torque_area_N_per_m", "green_xy",
                     "pk2_xy_N_per_m")}
    sc, load = scene, scene.load
    state = ("the load-free fabric (load.warp_max_N = 0, pure shear)" if load.warp_max_N == 0
             else f"both families pretensioned to {load.warp_max_N!r} N per yarn")
    mu_lat = sc.contact.lateral_friction_coefficient
    widths = [getattr(sc, f).width_m or getattr(sc, f).diameter_m for f in ("warp", "weft")]
    notes = (
        f"shear state: {state}; gamma 0 to {load.shear_angle_max_deg!r} deg in "
        f"{load.shear_steps} steps",
        f"mu = {sc.contact.friction_coefficient!r}; yarn widths warp {widths[0]!r} m, "
        f"weft {widths[1]!r} m; NR = {sc.contact.points}",
        f"lateral law: {_lateral_text(sc)}"
        + ("" if mu_lat is None else f", lateral mu = {mu_lat!r}"),
        "the model's friction is rigid-plastic; the law takes the curve as nonlinear",
        "elastic: what the model dissipates it gives back on unloading",
    ) + tuple(f"flagged at gamma = {r['shear_angle_deg']:.6g} deg: {r['validity']}"
              for r in used if r["validity"])
    return ShearCurve(col["shear_angle_deg"], col["shear_torque_area_N_per_m"] / thickness_m,
                      2.0 * col["green_xy"], col["pk2_xy_N_per_m"] / thickness_m,
                      f"the model's shear sweep of the scene {sc.name!r}",
                      "tau = shear_torque_area_N_per_m / t against shear_angle_deg",
                      "S_ab = pk2_xy_N_per_m / t against 2E_ab = 2 green_xy", notes)


def model_curve(scene: Scene, thickness_m: float, **path) -> tuple[ShearCurve, float]:
    """(the model's shear curve, the seconds its sweep took with the build) of ``scene`` at
    the export's state (:func:`shear_scene` with ``path``); SceneError if the path stops
    before γ_max."""
    from woven_nlp.loading.shear_sweep import shear_sweep

    sc = shear_scene(scene, **path)
    t0 = time.perf_counter()
    result = shear_sweep(sc, progress=False)
    result.raise_if_interrupted()
    if not result.complete:
        raise SceneError(f"the model's shear path of {sc.name!r} stops before γ = "
                         f"{sc.load.shear_angle_max_deg:g}°: {result.stopped}; lower "
                         f"{ANGLE_OPTION} or give a measured curve with --shear-data")
    return curve_from_rows(result.rows, sc, thickness_m), time.perf_counter() - t0


def check_increasing(curve: ShearCurve, fmt: str) -> None:
    """SceneError naming the angle where the ordinate the format writes (τ for LAW158,
    S_ab for LS-DYNA) or its abscissa (2E_ab) first fails to increase strictly."""
    if fmt == "openradioss":
        checks = (("tau", curve.stress_Pa, "LAW158's fct_ID3 takes a strictly positive "
                   "slope only"),)
    else:
        checks = (("2E_ab", curve.green_strain, "a curve's abscissae must increase"),
                  ("S_ab", curve.pk2_stress_Pa, "a falling shear stress is an unstable "
                   "material law"))
    for name, values, why in checks:
        bad = np.flatnonzero(np.diff(values) <= 0.0)
        if bad.size:
            k = int(bad[0])
            a, b = curve.angle_deg[k], curve.angle_deg[k + 1]
            raise SceneError(
                f"the model's shear curve does not increase from γ = {a:.6g}° to {b:.6g}° "
                f"({name} {values[k]:.6g} to {values[k + 1]:.6g}): {why}, and the export "
                f"drops no point; lower {ANGLE_OPTION} to {a:.6g} or give --shear-data")
