"""SIGTERM and SIGINT during a long sweep: the earlier set or a partial set marked as such.

A folder first holds a complete earlier set (3 increments). A long sweep
(40000 increments) into the same folder is then signalled at three moments:
while it starts (build, rest state), in the middle of the increments, and
as soon as its first temporary file appears (the final write). Each time the
folder must hold either the earlier set, byte for byte, or a whole new set
whose CSV rows are all converged increments and, if fewer than the sweep
asked for, whose last row and stderr line say it was interrupted; never a
short CSV that looks complete, never files of two runs side by side.
"""

import hashlib
import importlib.util
import os
import pty
import shutil
import signal
import subprocess
import sys
import threading
import time
import tomllib
from pathlib import Path

import pytest

from woven_nlp.cli.main import main

from strict_csv import read_strict

#: the sweep's output set (geometry.vtu only where meshio can write it)
SET = ("scene.toml", "sweep.csv", "sweep.png", "geometry.png") + (
    ("geometry.vtu",) if importlib.util.find_spec("meshio") else ())
#: increments enough that the sweep runs well past its 1 s progress delay (on the
#: default 96 segments: once the unit cell's load path ran as compiled calls, 20000
#: increments on 12 segments could end within the delay, and the "middle" signal with them)
STEPS = 40000
LONG = ["--preset", "glass-case1", "--contact-points", "1", "--steps", str(STEPS)]
EXIT = {signal.SIGTERM: 143, signal.SIGINT: 130}


def digest(folder: Path) -> dict:
    return {n: hashlib.sha256((folder / n).read_bytes()).hexdigest() for n in SET
            if (folder / n).exists()}


def signalled_run(out: Path, sig, moment):
    """Run the long sweep, signal it at ``moment`` (seconds after the start; "middle": as
    soon as its progress line shows, i.e. after 1 s of increments; "write": as soon as the
    first temporary file of the new set appears); (exit status, stderr, seconds)."""
    args = [sys.executable, "-m", "woven_nlp", "sweep", *LONG, "--out", str(out)]
    master, slave = pty.openpty()  # stderr a terminal: the sweep shows its progress line
    proc = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=slave, close_fds=True)
    os.close(slave)
    chunks = []
    progress = threading.Event()

    def read():
        while True:
            try:
                data = os.read(master, 4096)
            except OSError:  # the child closed the terminal
                return
            if not data:
                return
            chunks.append(data)
            if b"increment" in b"".join(chunks[-2:]):
                progress.set()

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    t0 = time.monotonic()
    if moment == "write":
        while proc.poll() is None and not any(p.name.startswith(".") for p in out.iterdir()):
            time.sleep(0.002)
    elif moment == "middle":
        assert progress.wait(timeout=60), "no progress line"
    else:
        time.sleep(moment)
    proc.send_signal(sig)
    rc = proc.wait(timeout=60)
    reader.join(timeout=10)
    os.close(master)
    text = b"".join(chunks).decode().replace("\r\n", "\n")
    # what stays on the terminal: the lines that are not the overwritten progress line
    lines = [ln.split("\r")[-1] for ln in text.split("\n")]
    lines = [ln for ln in lines if ln.strip() and not ln.strip().startswith("increment")]
    return rc, lines, text, time.monotonic() - t0


@pytest.fixture(scope="module")
def earlier_set(tmp_path_factory):
    out = tmp_path_factory.mktemp("earlier") / "o"
    assert main(["sweep", "--preset", "glass-case1", "--contact-points", "1", "--segments",
                 "12", "--steps", "3", "--out", str(out), "--quiet"]) == 0
    return out


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT], ids=["TERM", "INT"])
@pytest.mark.parametrize("moment", [0.9, "middle", "write"], ids=["start", "middle", "write"])
def test_signal_leaves_earlier_set_or_marked_partial_set(tmp_path, earlier_set, sig, moment):
    out = tmp_path / "o"
    shutil.copytree(earlier_set, out)
    earlier = digest(out)
    rc, lines, stderr, seconds = signalled_run(out, sig, moment)
    print(f"signal after {seconds:.2f} s, exit {rc}: {lines}")
    assert "Traceback" not in stderr
    now = digest(out)
    assert sorted(p.name for p in out.iterdir()) == sorted(SET)  # no temporary file left
    if moment == "middle":  # the increments had started: a partial set
        assert now != earlier
    if now == earlier:  # stopped before its files were complete
        assert lines == [] if rc == -sig else len(lines) == 1 and "nothing written" in lines[0]
        # a signal before the CLI's handlers are installed ends Python by the signal itself
        assert rc in (EXIT[sig], -sig)
        return
    assert all(now[n] != earlier[n] for n in SET), "files of two runs side by side"
    scene = tomllib.loads((out / "scene.toml").read_text())
    assert scene["load"]["steps"] == STEPS
    rows = read_strict(out / "sweep.csv")
    assert all(r["status"].startswith("converged") for r in rows)
    loads = [r["load_warp_N"] for r in rows]
    step = 20.0 / STEPS
    # converged increments of the path, in order: k·ΔP for k = 0, 1, 2, ...
    assert loads == pytest.approx([k * step for k in range(len(rows))], abs=1e-9)
    for png in ("sweep.png", "geometry.png"):
        assert (out / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    if len(rows) < STEPS + 1:
        assert rows[-1]["status"].endswith(f"sweep interrupted ({sig.name}) after this row")
        assert all("interrupted" not in r["status"] for r in rows[:-1])
        assert rc == EXIT[sig]
        assert len(lines) == 1 and f"interrupted by {sig.name}" in lines[0]
    else:  # the signal came after the whole set was in place
        assert rc in (0, EXIT[sig])


def test_api_sweep_interrupted_keeps_the_converged_rows(tmp_path):
    """Ctrl-C in the third increment's solve: the rest state and two increments are kept."""
    from woven_nlp.scene import presets
    from woven_nlp.loading.loadpath import build_problem, sweep
    from woven_nlp.results.sweep_result import Interrupted
    from woven_nlp.numerics.state import Settings

    sc = presets.get("glass-case1").with_values({
        "contact.points": 1, "load.steps": 5, "discretization.segments_per_half_wave": 12})
    # the increment loop: the compiled path (Settings.compiled_path) calls no solve_increment
    problem = build_problem(sc, settings=Settings(compiled_path=False))
    solve, calls = problem.solve_increment, []

    def interrupted_third(*args, **kwargs):
        calls.append(args[0])
        if len(calls) == 3:
            raise Interrupted(signal.SIGTERM)
        return solve(*args, **kwargs)

    problem.solve_increment = interrupted_third
    r = sweep(sc, problem=problem, progress=False)
    assert r.interrupted == "SIGTERM" and not r.complete
    assert [row["load_warp_N"] for row in r.rows] == [0.0, 4.0, 8.0]
    assert r.rows[-1]["status"] == "converged; sweep interrupted (SIGTERM) after this row"
    assert "on the way to P_warp = 12 N" in r.stopped
    r.to_csv(tmp_path / "sweep.csv")
    assert len(read_strict(tmp_path / "sweep.csv")) == 3


def test_a_signal_taken_by_another_thread_inside_a_held_block_acts_after_the_block():
    """A SIGTERM that another thread of the process takes (a BLAS or pool thread: the main
    thread's mask does not stop it) while the output set is committed, or the folder probed,
    is deferred by the command line's handler until the block is through, then acts."""
    import threading

    from woven_nlp.cli.main import _raise_interrupted
    from woven_nlp.results.outputs import signals_held

    done, go = [], threading.Event()

    def other_thread():  # started before the block, so its own signal mask is open
        go.wait(timeout=10)
        signal.raise_signal(signal.SIGTERM)  # taken by this thread

    previous = signal.signal(signal.SIGTERM, _raise_interrupted)
    thread = threading.Thread(target=other_thread)
    thread.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            with signals_held():
                go.set()
                thread.join()
                for _ in range(1000):  # bytecodes at which Python runs the handler
                    pass
                done.append("the block finished")
        assert done == ["the block finished"]
    finally:
        signal.signal(signal.SIGTERM, previous)
