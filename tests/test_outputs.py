"""Every file a run writes reads back: CSVs through a strict reader (tests/strict_csv.py)."""

import pytest

from woven_nlp import presets
from woven_nlp.cli import main
from woven_nlp.loadpath import sweep
from woven_nlp.results import COLUMNS
from woven_nlp.scene import load_scene

from strict_csv import read_strict

FAST = ["--contact-points", "1", "--steps", "3", "--segments", "12"]


def patch_scene():
    """A 2 × 2 periodic patch: the second warp carries half the load."""
    return presets.get("glass-case1").with_values({
        "weave.warp_count": 2, "weave.weft_count": 2, "load.warp_factors": [1.0, 0.5],
        "contact.points": 1, "load.steps": 3, "discretization.segments_per_half_wave": 12})


def test_unit_cell_sweep_csv_is_plain_numbers(tmp_path):
    out = tmp_path / "o"
    assert main(["sweep", "--preset", "glass-case1", *FAST, "--out", str(out), "--quiet"]) == 0
    rows = read_strict(out / "sweep.csv")
    assert len(rows) == 4 and set(rows[0]) >= set(COLUMNS)
    # the strain is Δu / X⁰ of one yarn: the same number from the two columns
    scene = load_scene(out / "scene.toml")
    x0 = scene.weave.weft_count * scene.weave.weft_spacing_m
    last = rows[-1]
    # X⁰ is the rest projection, equal to the spacings to loadpath.REST_TOL = 1e-11
    assert last["strain_warp"] == pytest.approx(last["du_warp_m"] / x0, rel=1e-9)


def test_patch_sweep_csv_is_plain_numbers(tmp_path):
    result = sweep(patch_scene(), progress=False)
    assert result.domain == "periodic-patch"
    result.to_csv(tmp_path / "sweep.csv")
    rows = read_strict(tmp_path / "sweep.csv")
    assert [r["load_warp_N"] for r in rows] == pytest.approx([0.0, 20 / 3, 40 / 3, 20.0])


def test_sensitivity_csv_is_plain_numbers(tmp_path):
    out = tmp_path / "o"
    rc = main(["sensitivity", "--preset", "glass-case1", *FAST, "--param", "warp.diameter_m",
               "--param", "load.warp_max_N", "--output", "strain_warp", "--out", str(out)])
    assert rc == 0
    # the rest row's normalised derivative of a zero strain is NaN (its reason column says so)
    rows = read_strict(out / "sensitivity.csv", allow_nan="*")
    assert len(rows) == 4
    assert [r["load_warp_N"] for r in rows] == pytest.approx([0.0, 20 / 3, 40 / 3, 20.0])
