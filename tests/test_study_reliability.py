"""A study folder keeps and labels only what was computed for this study.

* a changed output set over a finished folder is refused (never a header over
  another column's numbers); curves turned on over a finished folder are
  computed, never a header-only curves.csv;
* study.csv's validity column says what sweep.csv's says, for the variant's rows;
* the journals hold whole chunks: a short write is continued, a full disk
  leaves them as they were before the chunk and the resumed study writes the
  uninterrupted tables; the command line then says what is kept;
* one study at a time in a folder (a lock); a corrupt journal is named with
  its line and field.

Every comparison is with a run of the same study into a fresh folder (an
independent computation of the same table) or with a sweep of the variant.
"""

import errno
import os

import pytest
from strict_csv import read_strict

from woven_nlp.cli import main as cli
from woven_nlp.loading.loadpath import sweep
from woven_nlp.study import StudyError, StudyTable, loads_study, run_study, variants
from woven_nlp.study.folder import CURVES, CURVES_JOURNAL, JOURNAL, TABLE, lock
from glass_scenes import study_head


STUDY = study_head() + """
[vary]
"warp.bending_stiffness_Nm2" = { values = [2.5e-7, 3.1e-7] }
"warp.tensile_modulus_Pa" = { values = [7.2e10, 1e6] }

[outputs]
columns = ["du_warp_m"]
curves = true
"""
SOFT = 1e6  # Pa: a yarn strain far over the 5 % the model holds for


def _study(text=STUDY):
    return loads_study(text)


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The study run once into a fresh folder: the tables every other run must equal."""
    out = tmp_path_factory.mktemp("reference")
    run_study(_study(), out, workers=1)
    return out


def _tables(out):
    return (StudyTable.read(out / TABLE).without_timing(), (out / CURVES).read_text())


def test_changed_output_columns_over_a_finished_folder_are_refused(tmp_path, reference):
    out = tmp_path / "o"
    run_study(_study(), out, workers=1)
    before = (out / CURVES).read_bytes()
    other = _study(STUDY.replace('columns = ["du_warp_m"]', 'columns = ["reaction_N"]'))
    with pytest.raises(StudyError, match="curves.csv holds other curves than this study's"):
        run_study(other, out, workers=1)
    assert (out / CURVES).read_bytes() == before
    assert read_strict(out / CURVES)[1]["du_warp_m"] > 0  # still the du_warp_m numbers


def test_curves_turned_on_over_a_finished_folder_are_computed(tmp_path, reference):
    out = tmp_path / "o"
    run_study(_study(STUDY.replace("curves = true", "curves = false")), out, workers=1)
    assert not (out / CURVES).exists()
    run = run_study(_study(), out, workers=1)
    assert run.computed == 4  # no kept variant had its curve
    assert _tables(out) == _tables(reference)
    rows = read_strict(out / CURVES)
    assert sorted({int(r["variant"]) for r in rows}) == [0, 1, 2, 3]


def test_validity_column_says_what_the_sweep_says(reference):
    rows = read_strict(reference / TABLE)
    study = _study()
    for row, overrides in zip(rows, variants(study)):
        result = sweep(study.scene.with_values(overrides), progress=False)
        reasons = {v for r in result.rows for v in r["validity"].split("; ") if v}
        assert set(filter(None, row["validity"].split("; "))) == reasons
        # the soft yarn is strained beyond the model's 5 %; glass's 72 GPa is not
        assert ("yarn strain over 5 %" in reasons) == (overrides["warp.tensile_modulus_Pa"] == SOFT)


class Disk:
    """os.write with a budget of bytes (ENOSPC past it) and, with ``short``, at most
    half of each buffer written per call (a short write, as a full disk or a signal
    gives)."""

    def __init__(self, budget=None, short=False):
        self.budget, self.short, self.real = budget, short, os.write

    def write(self, fd, data):
        n = len(data)
        if self.short and n > 1:
            n //= 2
        if self.budget is not None:
            if self.budget == 0:
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
            n = min(n, self.budget)
            self.budget -= n
        return self.real(fd, bytes(data[:n]))


class Stop(Exception):
    pass


def _stop_after(chunks):
    def progress(p):
        if p.computed >= chunks:
            raise Stop
    return progress


def test_short_writes_are_continued(tmp_path, reference, monkeypatch):
    out = tmp_path / "o"
    monkeypatch.setattr(os, "write", Disk(short=True).write)
    with pytest.raises(Stop):
        run_study(_study(), out, workers=1, progress=_stop_after(2))
    monkeypatch.undo()
    assert [r[0] for r in read_strict_rows(out / JOURNAL)] == ["0", "1"]
    run = run_study(_study(), out, workers=1)
    assert (run.kept, run.computed) == (2, 2)
    assert _tables(out) == _tables(reference)


def test_a_signal_between_two_writes_leaves_whole_chunks(tmp_path, reference, monkeypatch):
    """SIGTERM's handler raises after a short write of a chunk: the journal is cut back to
    its chunks before, and the resumed study writes the uninterrupted tables."""
    from woven_nlp.results.sweep_result import Interrupted

    cut, short, whole = [], Disk(short=True), Disk()

    def write(fd, data):
        if cut:  # the signal before the rest of the chunk
            raise Interrupted(15)
        if bytes(data[:6]) == b"2,0.0,":  # variant 2's curve (chunk 3): half of it written
            cut.append(fd)
            return short.write(fd, data)
        return whole.write(fd, data)

    out = tmp_path / "o"
    monkeypatch.setattr(os, "write", write)
    with pytest.raises(KeyboardInterrupt):
        run_study(_study(), out, workers=1)
    monkeypatch.undo()
    kept = {r[0] for r in _journal(out / JOURNAL, read_strict_rows)}
    curves = _journal(out / CURVES_JOURNAL, read_strict)
    assert kept and all(sum(int(r["variant"]) == int(v) for r in curves) == 5 for v in kept)
    assert len(curves) == 5 * len(kept)  # no rows of a chunk cut short
    run_study(_study(), out, workers=1)
    assert _tables(out) == _tables(reference)


def read_strict_rows(path):
    return [list(r.values()) for r in read_strict(path, text_columns={"variant", "status",
                                                                        "reason", "validity"})]


@pytest.mark.parametrize("budget", [150, 500, 900])
def test_a_full_disk_keeps_whole_chunks_and_says_so(tmp_path, reference, monkeypatch, capsys,
                                                    budget):
    """The disk fills after ``budget`` bytes of the journals (the header and some chunks
    fit, a chunk's curve is cut): exit 3, one line naming the journal and saying what is
    kept; each journalled variant has its whole curve, and the resumed study writes the
    uninterrupted tables."""
    (tmp_path / "study.toml").write_text(STUDY)
    out = tmp_path / "o"
    monkeypatch.setattr(os, "write", Disk(budget=budget).write)
    rc = cli.main(["study", str(tmp_path / "study.toml"), "--workers", "1", "--out", str(out),
                   "--quiet"])
    monkeypatch.undo()
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 3 and len(err) == 1, err
    assert "No space left on device" in err[0] and ".journal.csv" in err[0]
    assert "kept" in err[0] and "unchanged" not in err[0]
    kept = {r[0] for r in _journal(out / JOURNAL, read_strict_rows)}
    curves = _journal(out / CURVES_JOURNAL, read_strict)
    assert bool(kept) == (budget > 150)  # 150 B: not even the header of both journals
    for v in kept:  # 5 rows a variant: the rest state and the 4 steps
        assert sum(int(r["variant"]) == int(v) for r in curves) == 5
    assert cli.main(["study", str(tmp_path / "study.toml"), "--workers", "1", "--out", str(out),
                     "--quiet"]) == 0
    assert _tables(out) == _tables(reference)


def _journal(path, read):
    """The rows of a journal (none if the disk took not even its header)."""
    return read(path) if path.exists() and path.stat().st_size else []


def test_a_second_study_into_a_locked_folder_refuses_in_one_line(tmp_path, capsys):
    (tmp_path / "study.toml").write_text(STUDY)
    out = tmp_path / "o"
    out.mkdir()
    held = lock(out)  # as a running study holds it
    try:
        rc = cli.main(["study", str(tmp_path / "study.toml"), "--workers", "1", "--out",
                       str(out), "--quiet"])
        err = capsys.readouterr().err.strip().splitlines()
        assert rc == 2 and len(err) == 1 and "another study is running into" in err[0]
        assert not (out / TABLE).exists() and not (out / JOURNAL).exists()
    finally:
        os.close(held)
    assert cli.main(["study", str(tmp_path / "study.toml"), "--workers", "1", "--out",
                     str(out), "--quiet"]) == 0  # released: the same command now runs
    again = tmp_path / "again"
    with pytest.raises(StudyError, match="another study"):  # and holds it while it runs
        run_study(_study(), again, workers=1, progress=lambda p: lock(again))


@pytest.mark.parametrize("name, line, needle", [
    (JOURNAL, "x7,2.5e-07,72000000000.0,ok,,,0.1\n", "line 2: variant = 'x7' is not an integer"),
    (JOURNAL, '0,"2.5e-07\n', "line 2: not a table woven-nlp wrote"),
    (CURVES_JOURNAL, "0,abc,0.0,0.0\n", "line 2: load_warp_N = 'abc' is not a number"),
    (CURVES_JOURNAL, "0,0.0\n", "line 2: 2 cells, the header 4"),
], ids=["variant", "quote", "load", "cells"])
def test_a_corrupt_journal_is_named_with_its_line_and_field(tmp_path, capsys, name, line, needle):
    (tmp_path / "study.toml").write_text(STUDY)
    out = tmp_path / "o"
    out.mkdir()
    head = {JOURNAL: "variant,warp.bending_stiffness_Nm2,warp.tensile_modulus_Pa,status,reason,"
                     "validity,rest_crimp_warp,rest_crimp_weft,seconds\n",
            CURVES_JOURNAL: "variant,load_warp_N,load_weft_N,du_warp_m\n"}[name]
    (out / name).write_text(head + line)
    rc = cli.main(["study", str(tmp_path / "study.toml"), "--workers", "1", "--out", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1, err
    assert str(out / name) in err[0] and needle in err[0]


def test_pool_workers_say_nothing_with_quiet(tmp_path, capfd, reference):
    """The soft variants leave the model's validity: the table says so (validity), the
    pool's workers print nothing of it, as the study's own process does not."""
    (tmp_path / "study.toml").write_text(STUDY)
    out = tmp_path / "o"
    assert cli.main(["study", str(tmp_path / "study.toml"), "--workers", "2", "--out",
                     str(out), "--quiet"]) == 0
    captured = capfd.readouterr()
    assert captured.err == ""
    assert _tables(out) == _tables(reference)
