"""Weave patterns (docs/model.md §11): named matrices written out by hand, the smallest repeat,
one fabric up to a shift, crossing signs against the engine's plain weave, bad patterns."""

import subprocess
import sys
import tomllib

import numpy as np
import pytest

from woven_nlp.scene import presets, weaves
from woven_nlp.cli.main import main
from woven_nlp.solve.domains import choose_domain
from woven_nlp.model.patch import build_patch
from woven_nlp.scene.schema import loads_scene

# Written out by hand from docs/model.md §11 (rows = warps, columns = wefts, 1 = warp on top).
HAND = {
    "plain": [[1, 0],
              [0, 1]],
    # each warp over 2 then under 1, the start one weft further on the next warp
    "twill-2/1": [[1, 1, 0],
                  [0, 1, 1],
                  [1, 0, 1]],
    "twill-2/2": [[1, 1, 0, 0],
                  [0, 1, 1, 0],
                  [0, 0, 1, 1],
                  [1, 0, 0, 1]],
    "twill-3/1": [[1, 1, 1, 0],
                  [0, 1, 1, 1],
                  [1, 0, 1, 1],
                  [1, 1, 0, 1]],
    # the plain weave with pairs of yarns acting as one
    "basket-2/2": [[1, 1, 0, 0],
                   [1, 1, 0, 0],
                   [0, 0, 1, 1],
                   [0, 0, 1, 1]],
    # under 1 and over 4, the interlacing 2 wefts further on each warp: wefts 0, 2, 4, 1, 3
    "satin-5": [[0, 1, 1, 1, 1],
                [1, 1, 0, 1, 1],
                [1, 1, 1, 1, 0],
                [1, 0, 1, 1, 1],
                [1, 1, 1, 0, 1]],
    # under 1 and over 7, moving by 3: wefts 0, 3, 6, 1, 4, 7, 2, 5
    "satin-8": [[0, 1, 1, 1, 1, 1, 1, 1],
                [1, 1, 1, 0, 1, 1, 1, 1],
                [1, 1, 1, 1, 1, 1, 0, 1],
                [1, 0, 1, 1, 1, 1, 1, 1],
                [1, 1, 1, 1, 0, 1, 1, 1],
                [1, 1, 1, 1, 1, 1, 1, 0],
                [1, 1, 0, 1, 1, 1, 1, 1],
                [1, 1, 1, 1, 1, 0, 1, 1]],
}


@pytest.mark.parametrize("name", sorted(HAND))
def test_named_pattern_is_the_hand_written_matrix(name):
    np.testing.assert_array_equal(weaves.pattern_matrix(name), np.array(HAND[name]))
    # every named pattern is already its smallest repeat
    np.testing.assert_array_equal(weaves.smallest_repeat(name), np.array(HAND[name]))


@pytest.mark.parametrize("name, over, under", [("twill-3/1", 3, 1), ("twill-2/1", 2, 1)])
def test_twill_rule_warp_by_warp(name, over, under):
    """Each warp over n consecutive wefts (cyclically) then under m; the next warp's start
    is one weft further: row k + 1 is row k rolled by one column."""
    p = weaves.pattern_matrix(name)
    r = over + under
    assert p.shape == (r, r)
    for k in range(r):
        start = k  # warp k starts its float over weft k
        over_wefts = sorted((start + i) % r for i in range(over))
        assert sorted(np.flatnonzero(p[k])) == over_wefts
        np.testing.assert_array_equal(p[(k + 1) % r], np.roll(p[k], 1))


def test_twill_one_one_is_the_plain_weave():
    np.testing.assert_array_equal(weaves.pattern_matrix("twill-1/1"), np.array(HAND["plain"]))


def test_smallest_repeat_of_a_tiling():
    plain = np.array(HAND["plain"])
    np.testing.assert_array_equal(weaves.smallest_repeat(np.tile(plain, (3, 2)).tolist()), plain)
    twill = np.array(HAND["twill-2/1"])
    np.testing.assert_array_equal(weaves.smallest_repeat(np.tile(twill, (2, 4)).tolist()), twill)
    # periodic in rows only: rows 2-3 repeat rows 0-1, the three columns are no tiling
    half = [[1, 0, 0], [0, 1, 1], [1, 0, 0], [0, 1, 1]]
    np.testing.assert_array_equal(weaves.smallest_repeat(half), [[1, 0, 0], [0, 1, 1]])
    # the basket is no tiling of the plain weave (its pairs are not a smaller period)
    assert weaves.smallest_repeat("basket-2/2").shape == (4, 4)


def test_same_fabric_up_to_a_cyclic_shift():
    satin = np.array(HAND["satin-5"])
    assert weaves.same_fabric(np.roll(satin, (1, 3), axis=(0, 1)).tolist(), "satin-5")
    assert weaves.same_fabric([[0, 1], [1, 0]], "plain")          # shifted by one yarn
    assert weaves.same_fabric(np.tile([[0, 1], [1, 0]], (2, 2)).tolist(), "plain")
    assert weaves.same_fabric("twill-1/1", "plain")
    # the left-hand twill is the mirror image, not a shift; twill 2/2 is no basket
    left = [[1, 1, 0], [1, 0, 1], [0, 1, 1]]
    assert not weaves.same_fabric(left, "twill-2/1")
    assert not weaves.same_fabric("twill-2/2", "basket-2/2")
    assert not weaves.same_fabric("satin-5", "twill-2/1")


def test_plain_signs_are_the_engines_plain_weave():
    """patch.build_patch: warp k on top at crossing (j, k) when j + k is even."""
    scene = presets.get("glass-case1").with_values({
        "weave.warp_count": 4, "weave.weft_count": 4, "contact.points": 1,
        "discretization.segments_per_half_wave": 12})
    engine = build_patch(scene, "periodic-patch").sign
    ours = weaves.crossing_signs("plain", 4, 4)
    assert ours.shape == engine.shape == (4, 4)
    np.testing.assert_array_equal(ours, engine)
    by_hand = [[1, -1, 1, -1], [-1, 1, -1, 1], [1, -1, 1, -1], [-1, 1, -1, 1]]
    np.testing.assert_array_equal(ours, by_hand)


def test_crossing_signs_tile_the_repeat():
    # twill 2/1 on 6 warps x 3 wefts; signs indexed [weft j, warp k]
    s = weaves.crossing_signs("twill-2/1", 6, 3)
    assert s.shape == (3, 6)
    np.testing.assert_array_equal(s[:, 1], [-1, 1, 1])   # warp 1 over wefts 1, 2
    np.testing.assert_array_equal(s[:, 4], [-1, 1, 1])   # warp 4 = warp 1 + one repeat
    np.testing.assert_array_equal(s[:, 5], [1, -1, 1])   # warp 5 = warp 2: under weft 1


GLASS = presets.get("glass-case1").to_toml()
assert 'pattern = "plain"\n' in GLASS
NO_PATTERN = GLASS.replace('pattern = "plain"\n', "")


def test_toml_round_trip_of_both_forms():
    for text, value in (('"twill-2/2"', "twill-2/2"),
                        ("[[1, 0, 0], [0, 1, 0], [0, 0, 1]]", ((1, 0, 0), (0, 1, 0), (0, 0, 1)))):
        base = NO_PATTERN.replace("warp_count = 16", "warp_count = 12").replace(
            "weft_count = 16", "weft_count = 12")
        scene = loads_scene(base.replace("weft_count = 12\n",
                                         f"weft_count = 12\npattern = {text}\n"))
        assert scene.weave.pattern == value
        written = scene.to_toml()
        assert tomllib.loads(written)["weave"]["pattern"] == (
            value if isinstance(value, str) else [list(r) for r in value])
        assert loads_scene(written) == scene
    # the default is written out, so a scene file says which weave it is
    assert tomllib.loads(GLASS)["weave"]["pattern"] == "plain"
    assert loads_scene(NO_PATTERN).weave.pattern == "plain"


def test_dotted_override_of_the_pattern():
    scene = presets.get("glass-case1")
    shifted = scene.with_values({"weave.pattern": [[0, 1], [1, 0]]})
    assert shifted.weave.pattern == ((0, 1), (1, 0))
    assert choose_domain(shifted)[0] == "unit-cell"  # the plain weave, shifted: solved
    twill = scene.with_values({"weave.pattern": "twill-2/2"})
    assert choose_domain(twill)[0] == "periodic-patch"  # one repeat (test_weave_mechanics)


BAD_PATTERNS = [
    ("weave.pattern=plane", "weave.pattern = 'plane' is not a known weave (did you mean 'plain'?)"),
    ("weave.pattern=twill-2", "weave.pattern = 'twill-2' is not a twill"),
    ("weave.pattern=twill-0/2", "weave.pattern = 'twill-0/2' is not a twill"),
    ("weave.pattern=[]", "weave.pattern must be a weave name or a non-empty matrix"),
    ("weave.pattern=[[1,0],[0]]", "weave.pattern: ragged matrix, row 1 (warp 1)"),
    ("weave.pattern=[[1,0],[0,2]]", "weave.pattern[1][1] must be 0 or 1 (got 2)"),
    ("weave.pattern=[[1,0],[0,true]]", "weave.pattern[1][1] must be 0 or 1 (got True)"),
    ("weave.pattern=[[1,1],[0,0]]", "weave.pattern: warp 0 (row 0) never changes side"),
    ("weave.pattern=[[1,0],[1,0]]", "weave.pattern: weft 0 (column 0) never changes side"),
    ("weave.pattern=3", "weave.pattern must be a weave name or a non-empty matrix"),
    ("weave.pattern=twill-2/1", "weave.warp_count = 16 is not a multiple of the repeat"),
    ("weave.pattern=[[1,0,0],[0,1,1]]", "weave.weft_count = 16 is not a multiple of the repeat"),
    ("weave.pattern=satin-5", "weave.warp_count = 16 is not a multiple of the repeat of 'satin-5'"),
    ("weave.pattern=[[1,0,0],[0,1,1],[1,0,1]]", "weave.warp_count = 16 is not a multiple"),
]


@pytest.mark.parametrize("setting, message", BAD_PATTERNS)
def test_bad_pattern_exits_2_with_one_line(setting, message, tmp_path, capsys):
    out = tmp_path / "o"
    rc = main(["sweep", "--preset", "glass-case1", "--set", setting, "--out", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2
    assert len(err) == 1 and message in err[0], err
    assert not out.exists()


def test_bad_pattern_from_the_shell(tmp_path):
    out = tmp_path / "o"
    res = subprocess.run([sys.executable, "-m", "woven_nlp", "sweep", "--preset", "glass-case1",
                          "--set", "weave.warp_count=10", "--set", "weave.weft_count=12",
                          "--set", "weave.pattern=satin-5", "--out", str(out)],
                         capture_output=True, text=True)
    assert res.returncode == 2 and "Traceback" not in res.stderr
    err = res.stderr.strip().splitlines()
    assert len(err) == 1 and "weave.weft_count = 12 is not a multiple of the repeat" in err[0]
    assert not out.exists()
