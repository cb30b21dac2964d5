"""The command line: outputs, exit codes, one-line errors, nothing written on bad input."""

import csv
import subprocess
import sys

import pytest

from woven_nlp.cli.main import main


def run(*args):
    return subprocess.run([sys.executable, "-m", "woven_nlp", *args], capture_output=True,
                          text=True)


def test_presets_lists_one_line_each():
    out = run("presets")
    assert out.returncode == 0
    lines = out.stdout.strip().splitlines()
    assert [line.split()[0] for line in lines] == ["carbon-case1", "carbon-case2", "glass-case1",
                                                  "glass-case2", "pet", "satin-5", "twill-2-2"]


def test_sweep_writes_csv_figure_and_resolved_scene(tmp_path, capsys):
    out = tmp_path / "o"
    rc = main(["sweep", "--preset", "glass-case1", "--steps", "4", "--contact-points", "3",
               "--set", "warp.tensile_modulus_Pa=2e9", "--out", str(out)])
    assert rc == 0
    rows = list(csv.DictReader(open(out / "sweep.csv")))
    assert len(rows) == 5 and all(r["status"] == "converged" for r in rows)
    assert float(rows[-1]["load_warp_N"]) == 20.0
    assert (out / "sweep.png").stat().st_size > 10_000
    text = (out / "scene.toml").read_text()
    assert "tensile_modulus_Pa = 2000000000.0" in text and "points = 3" in text
    printed = capsys.readouterr().out
    assert "rest crimp warp" in printed and "wall" in printed


@pytest.mark.parametrize("args, message", [
    (["sweep", "--preset", "nope"], "unknown preset 'nope'"),
    (["sweep", "--preset", "glass-case1", "--contact-points", "0"], "contact.points must be >= 1"),
    (["sweep", "--preset", "glass-case1", "--set", "warp.diameter_m=-1"], "warp.diameter_m must be > 0"),
    (["sweep", "--preset", "glass-case1", "--set", "warp.diametr_m=1"], "did you mean 'warp.diameter_m'"),
    (["sweep", "--preset", "glass-case1", "--set", "noequals"], "--set expects KEY=VALUE"),
    (["sweep"], "no scene"),
    (["sweep", "--preset", "glass-case1", "--bogus"], "unrecognized arguments"),
])
def test_bad_input_exit_2_one_line_nothing_written(tmp_path, args, message):
    out = tmp_path / "o"
    res = run(*args, "--out", str(out)) if args != ["sweep", "--preset", "glass-case1", "--bogus"] \
        else run(*args)
    assert res.returncode == 2
    err = res.stderr.strip().splitlines()
    assert len(err) == 1 and message in err[0] and "Traceback" not in res.stderr
    assert not out.exists()


def test_malformed_scene_file(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("name = 'x'\n[warp\n")
    res = run("sweep", str(bad), "--out", str(tmp_path / "o"))
    assert res.returncode == 2 and "malformed TOML" in res.stderr
    assert not (tmp_path / "o").exists()


def test_forced_failure_exit_3_partial_csv(tmp_path):
    # glass buckles at about -1.9 N (tests/physics/test_compression_stability.py): the
    # first increment, to -50 N, ends the branch
    out = tmp_path / "o"
    res = run("sweep", "--preset", "glass-case1", "--contact-points", "1", "--load-max", "-50",
              "--steps", "2", "--segments", "12", "--out", str(out), "--quiet")
    assert res.returncode == 3
    assert "stopped early" in res.stderr and "P_warp" in res.stderr
    rows = list(csv.DictReader(open(out / "sweep.csv")))
    # only the rest state, and its row says that the sweep ends there
    assert len(rows) == 1 and rows[0]["status"] == "converged; sweep stopped after this row"


def test_a_closed_pipe_ends_the_presets_listing_quietly():
    """``woven-nlp presets | head -1``: the reader goes away; exit 0 and nothing on stderr."""
    import subprocess
    import sys

    proc = subprocess.Popen([sys.executable, "-m", "woven_nlp", "presets"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE)
    proc.stdout.readline()
    proc.stdout.close()  # before the listing is through
    assert proc.wait(timeout=60) == 0
    assert proc.stderr.read() == b""
