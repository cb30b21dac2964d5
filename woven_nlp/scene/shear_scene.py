"""The scene keys of in-plane shear (docs/model.md §14) and their rules.

All optional, so that a scene without them loads, runs and writes unchanged::

    [contact]
    friction_coefficient = 0.3          # μ at the crossings; required when shear is asked
    lateral_friction_coefficient = 0.3  # μ_lat between parallel yarns (default μ)
    [warp]                              # and [weft]
    width_m = 0.58e-3                   # w_f (default diameter_m: the circular section)
    lateral_C_m = 0.1e-3                # in-plane Kawabata law, both or neither
    lateral_K_m_per_N = 5.0             #   (absent: laterally rigid, δ ≡ 0)
    [load]
    shear_angle_max_deg = 30.0          # 0 < |γ_max| < 90; its sign sets the sense
    shear_steps = 10                    # integer >= 1 when γ_max != 0
    shear_return = false                # true: back to 0 in as many steps
    [shear_test]                        # optional: the test reductions' geometry
    thickness_m = 1.2e-3                # t_fab (σ₁₂ = S₁₂/t_fab)
    frame_side_m = 0.2                  # picture frame L_pf, and its fabric's side L_fab
    frame_fabric_side_m = 0.15          #   (<= L_pf; default L_pf)
    bias_length_m = 0.3                 # bias extension H_b × W_b, both or neither,
    bias_width_m = 0.1                  #   H_b/W_b >= 2

This module imports no scene module (:mod:`woven_nlp.scene.schema` calls :func:`validate`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from woven_nlp.scene.errors import SceneError

#: The shear keys of each table that holds one: all optional (None = absent).
YARN_KEYS = ("width_m", "lateral_C_m", "lateral_K_m_per_N")
CONTACT_KEYS = ("friction_coefficient", "lateral_friction_coefficient")
LOAD_KEYS = ("shear_angle_max_deg", "shear_steps", "shear_return")
OPTIONAL_KEYS = ({("warp", k) for k in YARN_KEYS} | {("weft", k) for k in YARN_KEYS}
                 | {("contact", k) for k in CONTACT_KEYS} | {("load", k) for k in LOAD_KEYS})
#: Tables a scene may leave out.
OPTIONAL_TABLES = ("shear_test",)
#: Every shear key: read when the shear path runs, never when a problem is built.
RUN_TIME_KEYS = (*sorted(f"{t}.{k}" for t, k in OPTIONAL_KEYS),
                 *(f"shear_test.{k}" for k in ("thickness_m", "frame_side_m",
                                               "frame_fabric_side_m", "bias_length_m",
                                               "bias_width_m")))


@dataclass(frozen=True)
class ShearTest:
    """The geometry of a shear test the rows are reduced to (every key optional)."""

    thickness_m: float | None = None
    frame_side_m: float | None = None
    frame_fabric_side_m: float | None = None
    bias_length_m: float | None = None
    bias_width_m: float | None = None


@dataclass(frozen=True)
class ShearInputs:
    """A scene's shear keys with their defaults resolved (SI, radians)."""

    shear_max_rad: float
    steps: int
    back: bool
    mu: float
    mu_lateral: float
    widths_m: tuple[float, float]
    lateral_C_m: tuple[float, float] | None
    lateral_K_m_per_N: tuple[float, float] | None


def shear_asked(scene) -> bool:
    """Whether the scene asks for a shear sweep (load.shear_angle_max_deg set, not 0)."""
    value = scene.load.shear_angle_max_deg
    return value is not None and value != 0.0


def inputs(scene) -> ShearInputs:
    """The resolved shear inputs of a scene that asks for shear (:func:`shear_asked`)."""
    mu = scene.contact.friction_coefficient
    mu_lat = scene.contact.lateral_friction_coefficient
    has_law = scene.warp.lateral_C_m is not None or scene.weft.lateral_C_m is not None
    return ShearInputs(
        math.radians(scene.load.shear_angle_max_deg), scene.load.shear_steps,
        bool(scene.load.shear_return), mu, mu if mu_lat is None else mu_lat,
        tuple(_width(getattr(scene, f)) for f in ("warp", "weft")),
        tuple(getattr(scene, f).lateral_C_m or 0.0 for f in ("warp", "weft")) if has_law else None,
        tuple(getattr(scene, f).lateral_K_m_per_N or 0.0 for f in ("warp", "weft"))
        if has_law else None)


def _width(yarn) -> float:
    return yarn.diameter_m if yarn.width_m is None else yarn.width_m


def _positive(key: str, value, strict: bool = True) -> None:
    if value is not None and not (value > 0.0 if strict else value >= 0.0):
        raise SceneError(f"{key} must be {'>' if strict else '>='} 0 (got {value!r})")


def validate(scene) -> None:
    """SceneError naming the key for a shear key out of its range (the module docstring)."""
    contact, load, test = scene.contact, scene.load, scene.shear_test
    _positive("contact.friction_coefficient", contact.friction_coefficient, strict=False)
    _positive("contact.lateral_friction_coefficient", contact.lateral_friction_coefficient,
              strict=False)
    spacing = {"warp": scene.weave.warp_spacing_m, "weft": scene.weave.weft_spacing_m}
    for fam in ("warp", "weft"):
        yarn = getattr(scene, fam)
        _positive(f"{fam}.width_m", yarn.width_m)
        law = (yarn.lateral_C_m, yarn.lateral_K_m_per_N)
        if (law[0] is None) != (law[1] is None):
            given, missing = (("lateral_C_m", "lateral_K_m_per_N") if law[1] is None
                              else ("lateral_K_m_per_N", "lateral_C_m"))
            raise SceneError(f"{fam}.{missing} is missing: the in-plane Kawabata law takes "
                             f"both {fam}.lateral_C_m and {fam}.lateral_K_m_per_N, or neither "
                             f"(only {fam}.{given} given)")
        _positive(f"{fam}.lateral_C_m", law[0])
        _positive(f"{fam}.lateral_K_m_per_N", law[1])
        width = _width(yarn)
        if width > spacing[fam] or (width == spacing[fam] and law[0] is None):
            raise SceneError(
                f"{fam}.width_m = {width!r} m is over the {fam} spacing weave.{fam}_spacing_m = "
                f"{spacing[fam]!r} m: neighbouring {fam}s would overlap at rest (a width equal "
                "to the spacing needs the lateral law)")
        if law[0] is not None and not law[0] < width:
            raise SceneError(f"{fam}.lateral_C_m = {law[0]!r} m must be below the width "
                             f"{width!r} m (0 < C_lat < w)")
    angle = load.shear_angle_max_deg
    if angle is not None and not abs(angle) < 90.0:
        raise SceneError(f"load.shear_angle_max_deg must lie in (-90, 90) degrees (cos γ > 0; "
                         f"got {angle!r})")
    if load.shear_steps is not None and load.shear_steps < 0:
        raise SceneError(f"load.shear_steps must be >= 1 (got {load.shear_steps!r})")
    if shear_asked(scene):
        if contact.friction_coefficient is None:
            raise SceneError("contact.friction_coefficient is required for a shear sweep "
                             "(load.shear_angle_max_deg is set): μ scales the whole response "
                             "before locking and has no default")
        if not (load.shear_steps or 0) >= 1:
            raise SceneError(f"load.shear_steps must be an integer >= 1 when "
                             f"load.shear_angle_max_deg is set (got {load.shear_steps!r})")
    for key in ("thickness_m", "frame_side_m", "frame_fabric_side_m", "bias_length_m",
                "bias_width_m"):
        _positive(f"shear_test.{key}", getattr(test, key))
    if test.frame_fabric_side_m is not None:
        if test.frame_side_m is None:
            raise SceneError("shear_test.frame_side_m is missing: shear_test.frame_fabric_side_m "
                             "is the side of the fabric in that frame")
        if test.frame_fabric_side_m > test.frame_side_m:
            raise SceneError(f"shear_test.frame_fabric_side_m = {test.frame_fabric_side_m!r} m "
                             f"must not exceed shear_test.frame_side_m = {test.frame_side_m!r} m")
    if (test.bias_length_m is None) != (test.bias_width_m is None):
        missing = "bias_width_m" if test.bias_width_m is None else "bias_length_m"
        raise SceneError(f"shear_test.{missing} is missing: a bias-extension sample takes both "
                         "shear_test.bias_length_m and shear_test.bias_width_m, or neither")
    if test.bias_length_m is not None and not test.bias_length_m >= 2.0 * test.bias_width_m:
        raise SceneError(f"shear_test.bias_length_m = {test.bias_length_m!r} m must be at least "
                         f"twice shear_test.bias_width_m = {test.bias_width_m!r} m (Cao's "
                         "three zones need H_b >= 2 W_b)")
