"""Scenes: presets load and round-trip; every kind of bad input is rejected by name."""

import math

import pytest

from woven_nlp.scene import presets
from woven_nlp.scene.schema import SceneError, load_scene, loads_scene

GOOD = presets.get("glass-case1").to_toml()


@pytest.mark.parametrize("name", presets.names())
def test_preset_round_trips_through_toml(name, tmp_path):
    scene = presets.get(name)
    path = tmp_path / "s.toml"
    scene.write(path)
    again = load_scene(path)
    assert again == scene
    assert again.to_toml() == scene.to_toml()


def test_presets_are_the_papers():
    assert presets.names() == ["carbon-case1", "carbon-case2", "glass-case1", "glass-case2", "pet",
                               "satin-5", "twill-2-2"]
    g = presets.get("glass-case1")
    # Table 1: B = 0.31 N mm^2 = 0.31e-6 N m^2; docs/model.md §9 checks it as N_f E_f pi r^4 / 4
    assert g.warp.bending_stiffness_Nm2 == pytest.approx(1200 * 80e9 * math.pi * (8e-6) ** 4 / 4, rel=0.01)
    # K ∝ 1/E_T between the two cases; the paper prints K to 3 figures (rel 0.5/261 = 2e-3)
    g2 = presets.get("glass-case2")
    assert g2.warp.kawabata_K_m_per_N == pytest.approx(
        g.warp.kawabata_K_m_per_N * g.warp.transverse_modulus_Pa / g2.warp.transverse_modulus_Pa, rel=2e-3)
    pet = presets.get("pet")
    # Table 2: EI of a 0.45 mm rod at 8.26 GPa is 1.66e-5 N m^2 (the unit is N m^2)
    assert pet.weft.bending_stiffness_Nm2 == pytest.approx(
        8.26e9 * math.pi * (0.45e-3) ** 4 / 64, rel=0.01)
    assert 1 / pet.weave.warp_spacing_m == pytest.approx(1400)
    assert pet.weave.warp_count * pet.weave.warp_spacing_m == pytest.approx(0.05)


def test_with_values_overrides_by_dotted_key():
    s = presets.get("glass-case1").with_values({"warp.tensile_modulus_Pa": 2e9, "contact.points": 1})
    assert s.warp.tensile_modulus_Pa == 2e9 and s.contact.points == 1
    assert s.weft.tensile_modulus_Pa == 1.9e9
    with pytest.raises(SceneError, match="did you mean 'warp.tensile_modulus_Pa'"):
        s.with_values({"warp.tensile_modulus": 1.0})


def _edit(old, new):
    assert old in GOOD, old
    return GOOD.replace(old, new, 1)


BAD = {
    "malformed": ("name = \n", "malformed TOML"),
    "unknown key": (_edit("poisson_ratio = 0.8", "poisson_ratio = 0.8\npoison_ratio = 0.8"),
                    r"unknown key 'warp.poison_ratio' \(did you mean 'warp.poisson_ratio'\?\)"),
    "unknown table": (GOOD + "\n[wrap]\nx = 1\n", "unknown key 'wrap'"),
    "missing key": (_edit("steps = 50\n", ""), "missing key 'load.steps'"),
    "missing table": (GOOD.split("[domain]")[0], r"missing table \[domain\]"),
    "wrong type": (_edit("steps = 50", 'steps = "fifty"'), "load.steps must be an integer"),
    "float for int": (_edit("steps = 50", "steps = 50.5"), "load.steps must be an integer"),
    "bool for number": (_edit("warp_max_N = 20.0", "warp_max_N = true"), "load.warp_max_N must be a number"),
    "nan": (_edit("diameter_m = 0.00058", "diameter_m = nan"), "warp.diameter_m must be finite"),
    "inf": (_edit("warp_max_N = 20.0", "warp_max_N = inf"), "load.warp_max_N must be finite"),
    "negative modulus": (_edit("tensile_modulus_Pa = 1900000000.0", "tensile_modulus_Pa = -1.9e9"),
                         r"warp.tensile_modulus_Pa must be > 0 \(got -1900000000.0\)"),
    "zero C": (_edit("kawabata_C_m = 3e-07", "kawabata_C_m = 0.0"), "warp.kawabata_C_m must be > 0"),
    "poisson": (_edit("poisson_ratio = 0.8", "poisson_ratio = 1.2"), r"warp.poisson_ratio must be in \(0, 1\)"),
    "NR = 0": (_edit("points = 15", "points = 0"), "contact.points must be >= 1"),
    "steps = 0": (_edit("steps = 50", "steps = 0"), "load.steps must be >= 1"),
    "not woven": (_edit("warp_spacing_m = 0.001375", "warp_spacing_m = 0.0005"),
                  "weave.warp_spacing_m = 0.0005 cannot be woven"),
    "domain": (_edit('kind = "auto"', 'kind = "unitcell"'), "domain.kind must be one of"),
    "factors length": (_edit("biaxial_ratio = 0.0", "biaxial_ratio = 0.0\nwarp_factors = [1.0, 2.0]"),
                       "load.warp_factors must have 16 entries"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_input_is_rejected_with_its_message(case):
    text, message = BAD[case]
    with pytest.raises(SceneError, match=message):
        loads_scene(text)


def test_unknown_preset():
    with pytest.raises(SceneError, match="unknown preset 'glas'"):
        presets.get("glas")


def test_missing_file(tmp_path):
    with pytest.raises(SceneError, match="cannot read scene file"):
        load_scene(tmp_path / "none.toml")


def test_none_unsets_an_optional_key_and_names_a_required_one():
    from woven_nlp.scene import presets
    from woven_nlp.scene.schema import SceneError

    g = presets.get("glass-case1")
    wide = g.with_values({"warp.width_m": 0.7e-3})
    assert wide.warp.width_m == 0.7e-3
    assert wide.with_values({"warp.width_m": None}) == g
    with pytest.raises(SceneError, match="warp.diameter_m"):
        g.with_values({"warp.diameter_m": None})
