"""`woven-nlp fit`: the files it writes read back strictly, exit codes, one-line errors."""

import csv
import tomllib
from pathlib import Path

import numpy as np
import pytest

from woven_nlp.cli.main import main
from woven_nlp.fitting.fit_data import read_curve
from woven_nlp.scene.schema import load_scene

from fit_curves import pet_scene, tensile_csv

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
FIT_COLUMNS = ["parameter", "start", "value", "std_error", "ci95_low", "ci95_high",
               "identifiable"]
FAST = ["--preset", "pet", "--contact-points", "1", "--segments", "16"]


def read_fit_csv(path):
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    assert rows[0] == FIT_COLUMNS
    out = {}
    for r in rows[1:]:
        assert r[6] in ("true", "false")
        out[r[0]] = dict(zip(FIT_COLUMNS[1:6], map(float, r[1:6])), identifiable=r[6] == "true")
    return out


def read_numeric_csv(path, text_columns):
    with open(path, newline="") as fh:
        reader = csv.DictReader(fh)
        rows = list(reader)
    for r in rows:
        for k, v in r.items():
            if k not in text_columns:
                float(v)
    return rows


def test_compression_fit_writes_files_that_read_back(tmp_path, capsys):
    out = tmp_path / "o"
    rc = main(["fit", "--preset", "pet", "--data", str(EXAMPLES / "pet-warp-compression.csv"),
               "--param", "warp.kawabata_C_m", "--param", "warp.kawabata_K_m_per_N",
               "--out", str(out)])
    assert rc == 0
    assert sorted(p.name for p in out.iterdir()) == [
        "correlation.csv", "fit.csv", "fit.png", "fitted-scene.toml", "singular_values.csv"]
    rows = read_fit_csv(out / "fit.csv")
    c = rows["warp.kawabata_C_m"]
    assert c["identifiable"] and c["ci95_low"] < c["value"] < c["ci95_high"]
    # the example's noise is 1 % of C: the preset's C lies within a few standard errors
    assert abs(c["value"] - 0.56e-4) < 4 * c["std_error"]
    toml = tomllib.loads((out / "fitted-scene.toml").read_text())
    assert toml["warp"]["kawabata_C_m"] == c["value"]
    assert toml["name"] == "pet-fit"
    assert load_scene(out / "fitted-scene.toml").warp.kawabata_K_m_per_N == \
        rows["warp.kawabata_K_m_per_N"]["value"]
    corr = read_numeric_csv(out / "correlation.csv", {"parameter"})
    assert float(corr[0]["warp.kawabata_C_m"]) == pytest.approx(1.0, abs=1e-12)
    sv = read_numeric_csv(out / "singular_values.csv", {"determined"})
    assert [r["determined"] for r in sv] == ["true", "true"]
    assert (out / "fit.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "converged" in capsys.readouterr().out


def test_tensile_fit_scene_runs_in_sweep(tmp_path):
    truth = pet_scene()
    data = tensile_csv(truth, tmp_path / "t.csv", columns=("du_warp_m",))
    out = tmp_path / "o"
    start = 1.5 * truth.warp.bending_stiffness_Nm2
    rc = main(["fit", *FAST, "--set", f"warp.bending_stiffness_Nm2={start!r}", "--data",
               str(data), "--param", "warp.bending_stiffness_Nm2", "--out", str(out)])
    assert rc == 0
    value = read_fit_csv(out / "fit.csv")["warp.bending_stiffness_Nm2"]["value"]
    assert value == pytest.approx(truth.warp.bending_stiffness_Nm2, rel=1e-6)
    assert main(["sweep", str(out / "fitted-scene.toml"), "--quiet", "--out",
                 str(tmp_path / "s")]) == 0
    assert (tmp_path / "s" / "sweep.csv").exists()


def test_unconverged_fit_exits_3_with_the_best_point_named(tmp_path, capsys):
    truth = pet_scene()
    data = tensile_csv(truth, tmp_path / "t.csv", columns=("du_warp_m",))
    out = tmp_path / "o"
    rc = main(["fit", *FAST, "--set", "warp.bending_stiffness_Nm2=5e-6", "--data", str(data),
               "--param", "warp.bending_stiffness_Nm2", "--max-evaluations", "2",
               "--out", str(out)])
    assert rc == 3
    text = (out / "fitted-scene.toml").read_text()
    assert text.startswith("# BEST POINT SO FAR")
    assert tomllib.loads(text)["name"] == "pet-best-unconverged"
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "without convergence" in err[0]
    assert not list(out.glob(".*tmp*"))  # no temporary file of the output set left


GOOD = "# yarn = warp\nforce_N,compression_m\n1.0,1e-5\n2.0,2e-5\n3.0,2.5e-5\n"


@pytest.mark.parametrize("text, extra, message", [
    ("# yarn = warp\nforce_N,compression_m\n1.0,nan\n2.0,2e-5\n3.0,3e-5\n", [],
     "row 2, column compression_m: nan is not a finite number"),
    ("load_warp_N,du_warp_m\n0.0,0.0\n2.0,1e-4\n1.0,2e-4\n", [],
     "load_warp_N is not increasing at row 4"),
    ("# yarn = warp\nforce_N,compression_m\n-1.0,1e-5\n2.0,2e-5\n3.0,3e-5\n", [],
     "row 2: negative force_N"),
    ("load_warp,du_warp_m\n0.0,0.0\n1.0,1e-4\n", [], "column 'load_warp' has no unit"),
    ("load_warp_N,du_warp_mm\n0.0,0.0\n1.0,1e-4\n", [], "unknown unit 'mm'"),
    ("", [], "empty"),
    ("force_N,compression_m\n1.0,1e-5\n2.0,2e-5\n", [], "needs '# yarn = warp'"),
    ("# yarns = warp\n" + GOOD, [], "unknown header key 'yarns'"),
    ("load_warp_N,du_warp_m,colour\n0.0,0.0,1\n", [], "unknown column 'colour'"),
    (GOOD, ["--param", "warp.kawabata_K_m_per_Nx"], "not a key of the scene"),
    (GOOD, ["--param", "weave.warp_count"], "not a real-valued scene constant"),
    (GOOD, ["--noise", "compression_m=-1"], "--noise expects COLUMN=SIGMA"),
    (GOOD, ["--noise", "du_warp_m=1e-6"], "no measured column"),
])
def test_bad_input_exit_2_one_line_nothing_written(tmp_path, capsys, text, extra, message):
    data = tmp_path / "data.csv"
    data.write_text(text)
    out = tmp_path / "o"
    params = [a for a in extra if a.startswith("--param")] or ["--param"]
    args = ["fit", *FAST, "--data", str(data), *extra, "--out", str(out)]
    if params == ["--param"]:
        args += ["--param", "warp.kawabata_C_m"]
    rc = main(args)
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2
    assert len(err) == 1 and message in err[0], err
    assert not out.exists()


def test_missing_data_file_is_one_line(tmp_path, capsys):
    rc = main(["fit", *FAST, "--data", str(tmp_path / "nope.csv"), "--param",
               "warp.kawabata_C_m", "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "cannot read" in err[0]
    assert not (tmp_path / "o").exists()


def test_example_files_are_what_their_script_writes(tmp_path):
    """examples/ is reproducible from its stated preset, noise and seed (values to 1e-9 of the
    column's size: the sweep solves to IPOPT tol 1e-10)."""
    import importlib
    import sys

    sys.path.insert(0, str(EXAMPLES.parent / "scripts"))
    try:
        make = importlib.import_module("make_fit_examples").make
    finally:
        sys.path.pop(0)
    for written in make(tmp_path):
        new, old = read_curve(written), read_curve(EXAMPLES / written.name)
        assert (new.kind, new.yarn, list(new.measured), list(new.noise)) == \
            (old.kind, old.yarn, list(old.measured), list(old.noise))
        np.testing.assert_allclose(new.load, old.load, rtol=1e-12)
        for column in old.measured:
            size = np.max(np.abs(old.measured[column]))
            np.testing.assert_allclose(new.measured[column], old.measured[column], rtol=0,
                                       atol=1e-9 * size)
            assert new.noise[column] == pytest.approx(old.noise[column], rel=1e-9)
