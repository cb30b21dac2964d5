"""The study benchmark runs in its smoke mode (its figures are measurements, not tests)."""

from test_bench_smoke import _script


def test_bench_study_runs_and_reuses_the_build(capsys):
    """The study benchmark's smoke mode: every variant solved, none failed."""
    figures = _script("bench_study").main(["--smoke", "--profile-lines", "5"])
    out = capsys.readouterr().out
    assert "variants/s per core" in out and "speed-up" in out and "own time" in out
    assert figures["failed"] == 0 and figures["throughput"]["variants"] == 5
    # the engine's part: every increment of every variant on the compiled path
    assert "the engine alone" in out and figures["engine"]["virtual machine"]["compiled"]
