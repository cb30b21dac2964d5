"""`woven-nlp sensitivity` and `woven-nlp fit` on a twill scene: exit 0, files read back."""

import tomllib

import numpy as np

from woven_nlp.cli.main import main
from woven_nlp.scene.schema import load_scene
from woven_nlp.derivatives.sensitivities import sensitivity

from fit_curves import pet_scene, tensile_csv
from strict_csv import read_strict

#: a 2/1 twill of 6 warps × 3 wefts, solved on one repeat (3 × 3)
TWILL = {"weave.pattern": "twill-2/1", "weave.warp_count": 6, "weave.weft_count": 3,
         "discretization.segments_per_half_wave": 6, "load.steps": 3}
KEY = "weft.bending_stiffness_Nm2"


def test_sensitivity_cli_on_a_twill_writes_what_the_api_computes(tmp_path, capsys):
    scene = pet_scene(**TWILL)
    path = tmp_path / "twill.toml"
    scene.write(path)
    out = tmp_path / "s"
    rc = main(["sensitivity", str(path), "--param", KEY, "--output", "du_warp_m",
               "--output", "crimp_weft", "--out", str(out)])
    assert rc == 0
    assert "derivatives of 2 columns in 1 parameters" in capsys.readouterr().out
    rows = read_strict(out / "sensitivity.csv", allow_nan=("*",))
    api = sensitivity(scene, [KEY], ["du_warp_m", "crimp_weft"])
    for o in ("du_warp_m", "crimp_weft"):
        written = np.array([r[f"d_{o}__d_{KEY}"] for r in rows])
        np.testing.assert_allclose(written, api.d(o, KEY), rtol=1e-9, atol=0.0)
    assert np.all(np.abs(api.d("crimp_weft", KEY)) > 0)
    assert tomllib.loads((out / "scene.toml").read_text())["weave"]["pattern"] == "twill-2/1"


def test_fit_cli_on_a_twill_exits_0_and_its_files_read_back(tmp_path):
    truth = pet_scene(**TWILL)
    path = tmp_path / "twill.toml"
    truth.write(path)
    data = tensile_csv(truth, tmp_path / "t.csv", columns=("du_warp_m",))
    out = tmp_path / "f"
    rc = main(["fit", str(path), "--data", str(data), "--param", KEY,
               "--noise", "du_warp_m=1e-6", "--out", str(out)])
    assert rc == 0
    (row,) = read_strict(out / "fit.csv", text_columns={"parameter", "identifiable"})
    true = truth.weft.bending_stiffness_Nm2
    assert row["parameter"] == KEY and row["identifiable"] == "true"
    assert abs(row["value"] - true) <= 1e-9 * true  # started at the truth, noise-free data
    assert row["ci95_low"] < true < row["ci95_high"] and row["std_error"] > 0
    fitted = tomllib.loads((out / "fitted-scene.toml").read_text())
    assert fitted["weave"]["pattern"] == "twill-2/1" and fitted["weft"]["bending_stiffness_Nm2"] \
        == row["value"]
    assert load_scene(out / "fitted-scene.toml").weave.warp_count == 6
