"""Every bad input: one line naming the field, exit 2 (or the API's exception), no build,
nothing written, the earlier files of --out intact.

Each CLI case runs with the model builders replaced by functions that fail
the test, so "refused before any work" is checked, not timed (the huge
``--steps`` / ``--segments`` cases among them).
"""

import errno
import hashlib
import math
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import woven_nlp
import woven_nlp.solve.factory
import woven_nlp.loading.loadpath
import woven_nlp.solve.patch.patch_problem
from woven_nlp.scene import presets
from woven_nlp.cli.main import main
from woven_nlp.scene.schema import SceneError

GLASS = ["--preset", "glass-case1"]
SMALL = ["--set", "weave.warp_count=2", "--set", "weave.weft_count=2"]
FAST = ["--contact-points", "1", "--steps", "2", "--segments", "12"]


def _no_build(*args, **kwargs):
    raise AssertionError("a model was built for a bad input")


@pytest.fixture
def no_build(monkeypatch):
    monkeypatch.setattr(woven_nlp.solve.factory, "build_unit_cell", _no_build)
    monkeypatch.setattr(woven_nlp.solve.patch.patch_problem, "PatchProblem", _no_build)


@pytest.fixture(scope="module")
def earlier_set(tmp_path_factory):
    out = tmp_path_factory.mktemp("earlier") / "o"
    assert main(["sweep", *GLASS, *FAST, "--out", str(out), "--quiet"]) == 0
    return out


def digest(folder: Path) -> dict:
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in folder.iterdir()}


# (id, arguments before --out, text the one line must hold); {tmp} is the test's folder
CLI_CASES = [
    ("preset", ["sweep", "--preset", "nope"], "unknown preset 'nope'"),
    ("points-0", ["sweep", *GLASS, "--contact-points", "0"], "contact.points must be >= 1"),
    ("points-huge", ["sweep", *GLASS, "--contact-points", "1000"], "contact.points = 1000 exceeds"),
    ("steps-0", ["sweep", *GLASS, "--steps", "0"], "load.steps must be >= 1"),
    ("steps-huge", ["sweep", *GLASS, "--steps", "1000000000"], "load.steps = 1000000000 exceeds"),
    ("steps-text", ["sweep", *GLASS, "--steps", "many"], "--steps: invalid int value"),
    ("segments-huge", ["sweep", *GLASS, "--segments", "100000"],
     "discretization.segments_per_half_wave = 100000 exceeds"),
    ("segments-1", ["sweep", *GLASS, "--segments", "1"], "segments_per_half_wave must be >= 2"),
    ("load-1e308", ["sweep", *GLASS, "--load-max", "1e308"], "load.warp_max_N = 1e+308 is over"),
    ("load-nan", ["sweep", *GLASS, "--load-max", "nan"], "load.warp_max_N must be finite"),
    ("load-inf", ["sweep", *GLASS, "--load-max", "inf"], "load.warp_max_N must be finite"),
    ("alpha-huge", ["sweep", *GLASS, "--alpha", "1e300"], "load.biaxial_ratio = 1e+300"),
    ("alpha-nan", ["sweep", *GLASS, "--alpha", "nan"], "load.biaxial_ratio must be finite"),
    ("domain", ["sweep", *GLASS, "--domain", "cell"], "domain.kind must be one of"),
    ("diameter", ["sweep", *GLASS, "--set", "warp.diameter_m=-1"], "warp.diameter_m must be > 0"),
    ("typo", ["sweep", *GLASS, "--set", "warp.diametr_m=1"], "did you mean 'warp.diameter_m'"),
    ("set-form", ["sweep", *GLASS, "--set", "noequals"], "--set expects KEY=VALUE"),
    ("poisson", ["sweep", *GLASS, "--set", "warp.poisson_ratio=1.5"], "warp.poisson_ratio must be in"),
    ("spacing", ["sweep", *GLASS, "--set", "weave.warp_spacing_m=1e-4"], "weave.warp_spacing_m"),
    ("factor-1e308", ["sweep", *GLASS, *SMALL, "--set", "load.warp_factors=[1e308, 1]"],
     "load.warp_factors[0] = 1e+308"),
    ("factor-negative", ["sweep", *GLASS, *SMALL, "--set", "load.warp_factors=[1, -1]"],
     "load.warp_factors[1] must be >= 0"),
    ("factor-count", ["sweep", *GLASS, *SMALL, "--set", "load.warp_factors=[1]"],
     "load.warp_factors must have 2 entries"),
    ("factor-scalar", ["sweep", *GLASS, *SMALL, "--set", "load.warp_factors=1"],
     "load.warp_factors must be a list"),
    ("factor-nan", ["sweep", *GLASS, *SMALL, "--set", "load.weft_factors=[1, nan]"],
     "load.weft_factors must be finite"),
    ("name-empty", ["sweep", *GLASS, "--set", "name=' '"], "name must not be empty"),
    ("steps-float", ["sweep", *GLASS, "--set", "load.steps=1.5"], "load.steps must be an integer"),
    ("compression-int", ["sweep", *GLASS, "--set", "contact.compression=3"],
     "contact.compression must be true or false"),
    ("count-1", ["sweep", *GLASS, "--set", "weave.warp_count=1"], "weave.warp_count must be >= 2"),
    ("count-huge", ["sweep", *GLASS, "--set", "weave.warp_count=20000"],
     "weave.warp_count = 20000 exceeds"),
    ("patch-huge", ["sweep", *GLASS, "--set", "weave.warp_count=200", "--set",
                    "weave.weft_count=200", "--domain", "periodic-patch"], "unknowns, over the limit"),
    ("modulus-text", ["sweep", *GLASS, "--set", "warp.tensile_modulus_Pa=abc"],
     "warp.tensile_modulus_Pa must be a number"),
    ("unknown-table", ["sweep", *GLASS, "--set", "yarn.diameter_m=1"], "unknown key 'yarn.diameter_m'"),
    ("missing-file", ["sweep", "{tmp}/absent.toml"], "cannot read scene file"),
    ("binary-file", ["sweep", "{tmp}/binary.toml"], "is not a TOML text file"),
    ("malformed", ["sweep", "{tmp}/malformed.toml"], "malformed TOML"),
    ("unknown-key", ["sweep", "{tmp}/unknown.toml"], "unknown key 'weave.colour'"),
    ("file-and-preset", ["sweep", "{tmp}/unknown.toml", *GLASS], "not both"),
    ("no-scene", ["sweep"], "no scene"),
    ("bogus-option", ["sweep", *GLASS, "--bogus"], "unrecognized arguments"),
    ("param-twice", ["sensitivity", *GLASS, "--param", "warp.diameter_m", "--param",
                     "warp.diameter_m"], "'warp.diameter_m' given twice"),
    ("output-twice", ["sensitivity", *GLASS, "--param", "warp.diameter_m", "--output",
                      "reaction_N", "--output", "reaction_N"], "'reaction_N' given twice"),
    ("param-unknown", ["sensitivity", *GLASS, "--param", "warp.colour"],
     "'warp.colour' is not a real-valued scene key"),
    ("output-status", ["sensitivity", *GLASS, "--param", "warp.diameter_m", "--output",
                       "status"], "'status' is not a differentiable result column"),
    ("factor-on-cell", ["sensitivity", *GLASS, *SMALL, "--param", "load.warp_factors[0]"],
     "'load.warp_factors[0]' is not a real-valued scene key of the unit-cell"),
    ("param-missing", ["sensitivity", *GLASS], "--param"),
    ("fit-data-nan", ["fit", *GLASS, "--data", "{tmp}/nan-data.csv", "--param",
                      "warp.kawabata_C_m"], "row 3, column compression_m: nan is not a finite"),
    ("fit-data-binary", ["fit", *GLASS, "--data", "{tmp}/binary.toml", "--param",
                         "warp.kawabata_C_m"], "binary.toml"),
    ("fit-data-missing", ["fit", *GLASS, "--data", "{tmp}/absent.csv", "--param",
                          "warp.kawabata_C_m"], "cannot read"),
    ("fit-param-unknown", ["fit", *GLASS, "--data", "{tmp}/data.csv", "--param", "warp.colour"],
     "'warp.colour' is not a key of the scene"),
    ("fit-param-integer", ["fit", *GLASS, "--data", "{tmp}/data.csv", "--param",
                           "weave.warp_count"], "not a real-valued scene constant"),
    ("study-typo", ["study", "{tmp}/typo-study.toml"], "study.sed"),
    ("study-malformed", ["study", "{tmp}/malformed.toml"], "malformed.toml"),
    ("study-binary", ["study", "{tmp}/binary.toml"], "binary.toml"),
    ("study-missing", ["study", "{tmp}/absent.toml"], "cannot read study file"),
    ("study-workers-0", ["study", "{tmp}/study.toml", "--workers", "0"], "--workers must be from 1 to"),
]

#: a measured compression curve (README: Fitting to measurements) and a study file
DATA = "# yarn = warp\nforce_N,compression_m\n1.0,1e-5\n2.0,2e-5\n3.0,2.5e-5\n"
STUDY = """[study]
scene = "glass-case1"
method = "grid"
seed = 1

[vary]
"warp.bending_stiffness_Nm2" = { values = [2.5e-7, 3.1e-7] }

[outputs]
columns = ["reaction_N"]
"""


def _scene_files(tmp: Path) -> None:
    (tmp / "binary.toml").write_bytes(b"\x89PNG\r\n\x1a\n\x00\xff\xfe binary")
    (tmp / "malformed.toml").write_text("name = 'x'\n[warp\n")
    text = presets.get("glass-case1").to_toml().replace("[weave]\n", "[weave]\ncolour = 1\n")
    (tmp / "unknown.toml").write_text(text)
    (tmp / "data.csv").write_text(DATA)
    (tmp / "nan-data.csv").write_text(DATA.replace("2e-5", "nan"))
    (tmp / "study.toml").write_text(STUDY)
    (tmp / "typo-study.toml").write_text(STUDY.replace("seed = 1", "sed = 1"))


def _one_line_error(err: str, needle: str) -> None:
    lines = err.strip().splitlines()
    assert len(lines) == 1, lines
    assert needle in lines[0] and lines[0].startswith("error: ")
    assert "Traceback" not in err


@pytest.mark.parametrize("args, needle", [c[1:] for c in CLI_CASES], ids=[c[0] for c in CLI_CASES])
def test_cli_bad_input(tmp_path, earlier_set, no_build, capsys, args, needle):
    _scene_files(tmp_path)
    out = tmp_path / "o"
    shutil.copytree(earlier_set, out)
    before = digest(out)
    rc = main([a.replace("{tmp}", str(tmp_path)) for a in args] + ["--out", str(out)])
    assert rc == 2
    _one_line_error(capsys.readouterr().err, needle)
    assert digest(out) == before  # nothing written, earlier files intact


@pytest.mark.parametrize("make, needle", [
    (lambda tmp: tmp / "a-file", "is an existing file"),
    (lambda tmp: tmp / "a-file" / "sub", "is a file, not a folder"),
], ids=["out-is-file", "out-under-file"])
def test_cli_bad_output_folder(tmp_path, no_build, capsys, make, needle):
    (tmp_path / "a-file").write_text("keep me\n")
    rc = main(["sweep", *GLASS, "--out", str(make(tmp_path))])
    assert rc == 2
    _one_line_error(capsys.readouterr().err, needle)
    assert (tmp_path / "a-file").read_text() == "keep me\n"


@pytest.mark.skipif(not Path("/sys").is_dir() or sys.platform != "linux", reason="Linux /sys")
def test_cli_unwritable_place(no_build, capsys):
    rc = main(["sweep", *GLASS, "--out", "/sys/woven-out"])
    assert rc == 2
    _one_line_error(capsys.readouterr().err, "cannot be written")


def test_full_disk_while_writing_keeps_the_earlier_set(tmp_path, earlier_set, capsys, monkeypatch):
    import matplotlib.figure

    out = tmp_path / "o"
    shutil.copytree(earlier_set, out)
    before = digest(out)

    def full(self, *args, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device", str(args[0]))

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", full)
    rc = main(["sweep", *GLASS, *FAST, "--steps", "3", "--out", str(out), "--quiet"])
    assert rc == 2
    _one_line_error(capsys.readouterr().err, "No space left on device")
    assert digest(out) == before  # the new scene.toml and CSV were not put in place


def test_binary_scene_as_subprocess_has_no_traceback(tmp_path):
    """The same refusal seen by a user: a separate process, its whole stderr."""
    _scene_files(tmp_path)
    res = subprocess.run([sys.executable, "-m", "woven_nlp", "sweep", str(tmp_path / "binary.toml"),
                          "--out", str(tmp_path / "o")], capture_output=True, text=True)
    assert res.returncode == 2
    _one_line_error(res.stderr, "is not a TOML text file")
    assert not (tmp_path / "o").exists()


# ------------------------------------------------------------------------------- the API
SCENE = presets.get("glass-case1").with_values({"contact.points": 1, "load.steps": 2})
PATCH = SCENE.with_values({"weave.warp_count": 2, "weave.weft_count": 2,
                           "load.warp_factors": [1.0, 0.5]})
API_CASES = [
    ("loads-nan", lambda: woven_nlp.sweep(SCENE, loads=[0, 1, math.nan]), ValueError, "loads[2]"),
    ("loads-empty", lambda: woven_nlp.sweep(SCENE, loads=[]), ValueError, "loads must hold"),
    ("loads-start", lambda: woven_nlp.sweep(SCENE, loads=[1, 2]), ValueError, "loads[0] must be 0"),
    ("loads-text", lambda: woven_nlp.sweep(SCENE, loads="0,1"), ValueError, "loads must be a list"),
    ("loads-huge", lambda: woven_nlp.sweep(SCENE, loads=[0, 1e308]), ValueError, "loads[1]"),
    ("loads-many", lambda: woven_nlp.sweep(SCENE, loads=[0.0] * 200_002), ValueError, "over the limit"),
    ("tol-negative", lambda: woven_nlp.sweep(SCENE, tol=-1), ValueError, "tol must be a positive"),
    ("tol-nan", lambda: woven_nlp.sweep(SCENE, tol=math.nan), ValueError, "tol must be a positive"),
    ("sens-twice", lambda: woven_nlp.sensitivity(SCENE, ["warp.diameter_m"] * 2), SceneError,
     "given twice"),
    ("sens-tol", lambda: woven_nlp.sensitivity(SCENE, ["warp.diameter_m"], tol=-1), ValueError,
     "tol must be a positive"),
    ("sens-weave-repeat-factor", lambda: woven_nlp.sensitivity(SCENE.with_values(
        {"weave.pattern": "twill-2/2", "weave.warp_count": 8, "weave.weft_count": 4}),
        ["load.warp_factors[5]"]), SceneError,
     "'load.warp_factors[5]': a scene under uniform load on a weave is solved on one repeat"),
    ("repeat-too-big", lambda: SCENE.with_values(
        {"weave.pattern": [[int((7 * i + j) % 97 == 0) for j in range(97)] for i in range(97)],
         "weave.warp_count": 97, "weave.weft_count": 97}), SceneError,
     "= 97 × 97 at 96 segments makes a patch NLP of about"),
    ("sens-factor-range", lambda: woven_nlp.sensitivity(PATCH, ["load.warp_factors[7]"]),
     SceneError, "'load.warp_factors[7]' is not a real-valued scene key of the periodic-patch"),
    ("scene-steps", lambda: SCENE.with_values({"load.steps": 10**9}), SceneError, "load.steps"),
    ("scene-surrogate", lambda: SCENE.with_values({"name": "a\ud800"}), SceneError, "name must be"),
    ("scene-factor", lambda: PATCH.with_values({"load.warp_factors": [1e308, 1]}), SceneError,
     "load.warp_factors[0]"),
]


@pytest.mark.parametrize("call, kind, needle", [c[1:] for c in API_CASES],
                         ids=[c[0] for c in API_CASES])
def test_api_bad_input(monkeypatch, call, kind, needle):
    monkeypatch.setattr(woven_nlp.solve.factory, "build_unit_cell", _no_build)
    monkeypatch.setattr(woven_nlp.solve.patch.patch_problem, "PatchProblem", _no_build)
    with pytest.raises(kind) as info:
        call()
    message = str(info.value)
    assert needle in message and "\n" not in message


def test_a_bug_is_exit_1_with_how_to_report_it(tmp_path, capsys, monkeypatch):
    def broken(*args, **kwargs):
        raise RuntimeError("an impossible state\nover two lines")

    monkeypatch.setattr(woven_nlp.loading.loadpath, "build_problem", broken)
    rc = main(["sweep", *GLASS, "--out", str(tmp_path / "o")])
    assert rc == 1
    _one_line_error(capsys.readouterr().err, "this is a bug")
    assert not (tmp_path / "o").exists()
    rc = main(["-v", "sweep", *GLASS, "--out", str(tmp_path / "o")])
    assert rc == 1 and "Traceback" in capsys.readouterr().err  # -v: the report to send
