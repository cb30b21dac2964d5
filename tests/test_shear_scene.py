"""The shear keys of a scene (woven_nlp.scene.shear_scene): optional, round-tripped, checked."""

from __future__ import annotations

import math
import tomllib

import pytest

from woven_nlp.scene import presets, shear_scene
from woven_nlp.scene.schema import SceneError, loads_scene

SHEAR = {"contact.friction_coefficient": 0.3, "load.shear_angle_max_deg": 30.0,
         "load.shear_steps": 6}


def test_a_scene_without_shear_keys_writes_no_shear_key():
    scene = presets.get("glass-case1")
    assert not shear_scene.shear_asked(scene)
    text = scene.to_toml()
    for word in ("friction", "width_m", "lateral", "shear"):
        assert word not in text


def test_shear_keys_round_trip_through_toml():
    scene = presets.get("glass-case1").with_values({
        **SHEAR, "contact.lateral_friction_coefficient": 0.2, "warp.width_m": 0.6e-3,
        "weft.lateral_C_m": 0.1e-3, "weft.lateral_K_m_per_N": 4.0, "load.shear_return": True,
        "shear_test.thickness_m": 1.2e-3, "shear_test.frame_side_m": 0.2,
        "shear_test.bias_length_m": 0.3, "shear_test.bias_width_m": 0.1})
    data = tomllib.loads(scene.to_toml())
    assert data["shear_test"]["bias_width_m"] == 0.1 and data["load"]["shear_return"] is True
    again = loads_scene(scene.to_toml())
    assert again == scene
    got = shear_scene.inputs(again)
    assert got.shear_max_rad == math.radians(30.0) and got.steps == 6 and got.back
    assert got.mu == 0.3 and got.mu_lateral == 0.2
    assert got.widths_m == (0.6e-3, 0.58e-3)  # the weft's default: its diameter
    assert got.lateral_C_m == (0.0, 0.1e-3)


def test_lateral_friction_defaults_to_the_crossing_friction():
    got = shear_scene.inputs(presets.get("glass-case1").with_values(SHEAR))
    assert got.mu_lateral == 0.3 and got.lateral_C_m is None and not got.back


@pytest.mark.parametrize("overrides, key", [
    ({"load.shear_angle_max_deg": 30.0, "load.shear_steps": 4}, "contact.friction_coefficient"),
    ({**SHEAR, "load.shear_angle_max_deg": 90.0}, "load.shear_angle_max_deg"),
    ({**SHEAR, "load.shear_angle_max_deg": -95.0}, "load.shear_angle_max_deg"),
    ({**SHEAR, "load.shear_steps": 0}, "load.shear_steps"),
    ({**SHEAR, "contact.friction_coefficient": -0.1}, "contact.friction_coefficient"),
    ({**SHEAR, "contact.lateral_friction_coefficient": -1.0}, "contact.lateral_friction_coefficient"),
    ({**SHEAR, "warp.width_m": 1.4e-3}, "warp.width_m"),
    ({**SHEAR, "weft.width_m": 1.375e-3}, "weft.width_m"),  # = spacing without a lateral law
    ({**SHEAR, "warp.width_m": -1e-3}, "warp.width_m"),
    ({**SHEAR, "warp.lateral_C_m": 1e-4}, "warp.lateral_K_m_per_N"),
    ({**SHEAR, "weft.lateral_K_m_per_N": 2.0}, "weft.lateral_C_m"),
    ({**SHEAR, "warp.lateral_C_m": 0.6e-3, "warp.lateral_K_m_per_N": 2.0}, "warp.lateral_C_m"),
    ({**SHEAR, "shear_test.thickness_m": 0.0}, "shear_test.thickness_m"),
    ({**SHEAR, "shear_test.frame_fabric_side_m": 0.1}, "shear_test.frame_side_m"),
    ({**SHEAR, "shear_test.frame_side_m": 0.1, "shear_test.frame_fabric_side_m": 0.2},
     "shear_test.frame_fabric_side_m"),
    ({**SHEAR, "shear_test.bias_length_m": 0.3}, "shear_test.bias_width_m"),
    ({**SHEAR, "shear_test.bias_length_m": 0.15, "shear_test.bias_width_m": 0.1},
     "shear_test.bias_length_m"),
    ({**SHEAR, "contact.friction_coefficient": math.nan}, "contact.friction_coefficient"),
])
def test_bad_shear_input_names_its_key(overrides, key):
    with pytest.raises(SceneError, match=key.replace(".", r"\.")):
        presets.get("glass-case1").with_values(overrides)


def test_a_width_equal_to_the_spacing_is_accepted_with_a_lateral_law():
    scene = presets.get("glass-case1").with_values({
        **SHEAR, "warp.width_m": 1.375e-3, "warp.lateral_C_m": 0.2e-3,
        "warp.lateral_K_m_per_N": 3.0})
    assert shear_scene.inputs(scene).widths_m[0] == 1.375e-3


def test_shear_test_table_rejects_unknown_keys():
    text = presets.get("glass-case1").to_toml() + "\n[shear_test]\nframe_sid_m = 0.2\n"
    with pytest.raises(SceneError, match="shear_test.frame_sid_m"):
        loads_scene(text)
