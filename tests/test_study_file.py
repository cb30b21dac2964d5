"""Study files: bad ones exit 2 naming the field and write nothing; the variants are
the documented draws (grid order, Latin-hypercube strata, the seeded Generator).
"""

import math
from pathlib import Path
from statistics import NormalDist

import numpy as np
import pytest

from woven_nlp.cli import main as cli
from woven_nlp.study import StudyError, load_study, loads_study, variants

BASE = """
[study]
scene = "glass-case1"
method = "{method}"
samples = {samples}
seed = 1

[set]
"contact.points" = 1

[vary]
"warp.bending_stiffness_Nm2" = {{ values = [2.5e-7, 3.1e-7, 3.7e-7] }}
"weave.weft_spacing_m" = {{ distribution = "normal", mean = 1.375e-3, std = 2e-5 }}

[outputs]
columns = ["du_warp_m", "reaction_N"]
at_load_N = [5.0, 20.0]
"""


def text(method="grid", samples=64, replace=()):
    t = BASE.format(method=method, samples=samples)
    for old, new in replace:
        assert old in t
        t = t.replace(old, new)
    return t


@pytest.mark.parametrize("replace, field", [
    (("seed = 1", "sed = 1"), "study.sed"),
    (('"warp.bending_stiffness_Nm2" =', '"warp.bending_stifness_Nm2" ='),
     "warp.bending_stifness_Nm2"),
    (('"contact.points" = 1', '"contact.pionts" = 1'), "contact.pionts"),
    (('distribution = "normal"', 'distribution = "gauss"'),
     'vary."weave.weft_spacing_m".distribution'),
    (("std = 2e-5", "std = -2e-5"), 'vary."weave.weft_spacing_m".std'),
    (("[2.5e-7, 3.1e-7, 3.7e-7]", "[]"), 'vary."warp.bending_stiffness_Nm2".values'),
    (("[2.5e-7, 3.1e-7, 3.7e-7]", '[2.5e-7, "stiff"]'),
     'vary."warp.bending_stiffness_Nm2".values[1]'),
    (('method = "grid"', 'method = "latin"'), "study.method"),
    (('"reaction_N"]', '"reaction_kN"]'), "outputs.columns"),
    (("at_load_N = [5.0, 20.0]", "at_load_N = [0.0]"), "outputs.at_load_N"),
    (("[outputs]", "[output]"), "[output]"),
    (('scene = "glass-case1"', 'scene = "glass-case9"'), "study.scene"),
])
def test_bad_study_file_exits_2_naming_the_field(tmp_path, capsys, replace, field):
    path = tmp_path / "study.toml"
    path.write_text(text(replace=[replace]))
    out = tmp_path / "out"
    assert cli.main(["study", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and field in err, err
    assert not out.exists()


@pytest.mark.parametrize("samples", [0, -3, 2.5])
def test_samples_must_be_positive_integers(samples):
    with pytest.raises(StudyError, match="study.samples"):
        loads_study(text("lhs", samples))


def test_grid_is_the_product_last_key_fastest_a_distribution_its_mean_and_one_sigma():
    vs = variants(loads_study(text("grid")))
    assert len(vs) == 9
    assert [v["warp.bending_stiffness_Nm2"] for v in vs[:4]] == [2.5e-7] * 3 + [3.1e-7]
    assert [v["weave.weft_spacing_m"] for v in vs[:3]] == [1.375e-3 - 2e-5, 1.375e-3,
                                                           1.375e-3 + 2e-5]


def test_latin_hypercube_puts_one_sample_in_each_stratum():
    n = 64
    vs = variants(loads_study(text("lhs", n)))
    assert len(vs) == n
    u = [NormalDist(1.375e-3, 2e-5).cdf(v["weave.weft_spacing_m"]) for v in vs]
    assert sorted(int(ui * n) for ui in u) == list(range(n))
    # the discrete key: each of the 3 values on a third of the strata (21 or 22 of 64)
    counts = [sum(v["warp.bending_stiffness_Nm2"] == b for v in vs) for b in (2.5e-7, 3.1e-7, 3.7e-7)]
    assert sorted(counts) == [21, 21, 22]


def test_monte_carlo_is_the_seeded_generator_and_repeats():
    study = loads_study(text("monte-carlo", 50))
    vs = variants(study)
    rng = np.random.default_rng(1)
    values = (2.5e-7, 3.1e-7, 3.7e-7)
    expected_b = [values[i] for i in rng.integers(0, 3, 50)]
    expected_s = rng.normal(1.375e-3, 2e-5, 50)
    assert [v["warp.bending_stiffness_Nm2"] for v in vs] == expected_b
    assert [v["weave.weft_spacing_m"] for v in vs] == expected_s.tolist()
    assert variants(study) == vs


def test_lognormal_has_the_stated_mean_and_standard_deviation():
    """Sample moments of 20000 draws within 4 standard errors (σ/√n for the mean,
    ~σ·√((κ−1)/4n) for the standard deviation, κ ≈ 3.3 the kurtosis at s/m = 0.1)."""
    study = loads_study(text("monte-carlo", 20000, [
        ('{ distribution = "normal", mean = 1.375e-3, std = 2e-5 }',
         '{ distribution = "lognormal", mean = 1.9e9, std = 1.9e8 }')]))
    x = np.array([v["weave.weft_spacing_m"] for v in variants(study)])
    assert abs(x.mean() - 1.9e9) < 4 * 1.9e8 / math.sqrt(x.size)
    assert abs(x.std() - 1.9e8) < 4 * 1.9e8 * math.sqrt(2.3 / 4 / x.size)
    assert x.min() > 0


def test_explicit_table_of_variants(tmp_path):
    (tmp_path / "variants.csv").write_text(
        "warp.bending_stiffness_Nm2,weave.warp_spacing_m,load.steps\n"
        "2.5e-7,1.375e-3,4\n3.1e-7,0.5e-3,3\n")
    study_text = text(replace=[('method = "grid"', 'method = "table"\ntable = "variants.csv"')])
    study_text = study_text[:study_text.index("[vary]")] + study_text[study_text.index("[outputs]"):]
    (tmp_path / "study.toml").write_text(study_text)
    study = load_study(tmp_path / "study.toml")
    assert study.keys == ("warp.bending_stiffness_Nm2", "weave.warp_spacing_m", "load.steps")
    assert variants(study) == [
        {"warp.bending_stiffness_Nm2": 2.5e-7, "weave.warp_spacing_m": 1.375e-3, "load.steps": 4},
        {"warp.bending_stiffness_Nm2": 3.1e-7, "weave.warp_spacing_m": 0.5e-3, "load.steps": 3}]
    (tmp_path / "variants.csv").write_text("load.steps\n1.5\n")
    with pytest.raises(StudyError, match="line 2, load.steps"):
        load_study(tmp_path / "study.toml")


def test_the_guide_example_is_a_valid_study():
    guide = (Path(__file__).resolve().parent.parent / "docs" / "guides" / "studies.md").read_text()
    block = guide[guide.index(":caption: study.toml\n") + len(":caption: study.toml\n"):]
    study = loads_study(block[:block.index("```")])
    assert study.keys == ("warp.bending_stiffness_Nm2", "weave.weft_spacing_m")
    assert len(variants(study)) == 9 and study.scene.contact.points == 1
