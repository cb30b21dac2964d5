"""SIGINT and SIGTERM at random moments of a study's solves: every run must stop with
exit 130 / 143 and one line, journal only finished (ok) variants, and resume to the
table of an uninterrupted run.

    python scripts/study_signal_check.py --moments 20 --seed 1
    python scripts/study_signal_check.py --points 15 --steps 20 --segments 48 --from-start

The study: variants of the unit cell of about half a second each (15000
increments of the compiled load path, NR = 1, on an idle core), solved in the
study's own process (--workers 1, so that the signal arrives inside the solver's
calls). For each moment the study runs in a fresh folder and is signalled a
uniform random time after its first journalled variant (SIGINT and SIGTERM in
turn), within the time of VARIANTS − 3 variants as the uninterrupted run took
them (so that the signal comes while variants are solved, not after the last),
then the same command is run again. With --from-start the moments run from 1 s
after the start to the end of the first variant (its build, CasADi's and the C
compiler's calls, and its solve): a signal there may also end Python before the
command line's handlers are in place, which counts as passed when nothing was
written. A line per moment, then "N passed, M failed"; exit status 1 if any
failed.
"""

from __future__ import annotations

import argparse
import os
import random
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from woven_nlp.study import StudyTable  # noqa: E402
from woven_nlp.study.folder import JOURNAL, TABLE  # noqa: E402
from woven_nlp.study.table import read_rows  # noqa: E402

VARIANTS = 12
STUDY = """
[study]
scene = "glass-case1"
method = "grid"
chunk = 1

[set]
"contact.points" = {points}
"load.steps" = {steps}
"discretization.segments_per_half_wave" = {segments}

[vary]
"warp.bending_stiffness_Nm2" = {{ values = {values} }}

[outputs]
columns = ["du_warp_m", "reaction_N"]
at_load_N = [10.0]
stiffness = ["secant"]
curves = false
"""
EXIT = {signal.SIGINT: 130, signal.SIGTERM: 143}


def study_command(study: Path, out: Path) -> list[str]:
    return [sys.executable, "-m", "woven_nlp", "study", str(study), "--workers", "1",
            "--out", str(out), "--quiet"]


def one_moment(folder: Path, study: Path, sig, delay_s: float, reference,
               from_start: bool = False) -> tuple[bool, str]:
    out = folder / "out"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen(study_command(study, out), env=env, stderr=subprocess.PIPE,
                            stdout=subprocess.DEVNULL, text=True)
    deadline = time.monotonic() + 300
    while not from_start and time.monotonic() < deadline and proc.poll() is None \
            and not read_rows(out / JOURNAL)[1]:
        time.sleep(0.005)
    time.sleep(delay_s)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=300)
    header, rows = read_rows(out / JOURNAL)
    statuses = sorted({r[header.index("status")] for r in rows})
    lines = err.strip().splitlines()
    problems = []
    if from_start and proc.returncode == -sig and not rows and not lines:
        pass  # the signal came before the command line's handlers: Python ended by it
    elif proc.returncode != EXIT[sig]:
        problems.append(f"exit {proc.returncode}, not {EXIT[sig]}")
    elif len(lines) != 1 or f"interrupted by {sig.name}" not in lines[0]:
        problems.append(f"stderr {lines!r}")
    if statuses not in ([], ["ok"]):
        problems.append(f"journalled statuses {statuses}")
    kept = len(rows)
    again = subprocess.run(study_command(study, out), env=env, capture_output=True, text=True)
    if again.returncode != 0:
        problems.append(f"resume exit {again.returncode}: {again.stderr.strip()}")
    elif StudyTable.read(out / TABLE).without_timing() != reference:
        problems.append("the resumed table differs from the uninterrupted one")
    what = f"{sig.name} {delay_s:.2f} s after the {'start' if from_start else 'first variant'}" \
           f": exit {proc.returncode}, {kept} of {VARIANTS} variants kept"
    return not problems, what + ("" if not problems else "; " + "; ".join(problems))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--moments", type=int, default=20)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--most-s", type=float, default=6.0,
                        help="latest moment after the first journalled variant (s), at most "
                             "the time of VARIANTS - 3 variants")
    parser.add_argument("--points", type=int, default=1, help="contact.points (NR)")
    parser.add_argument("--steps", type=int, default=15000, help="load.steps")
    parser.add_argument("--segments", type=int, default=12,
                        help="discretization.segments_per_half_wave")
    parser.add_argument("--from-start", action="store_true",
                        help="signal from 1 s after the start to the end of the first "
                             "variant's build and solve (as the uninterrupted run took "
                             "them), instead of after the first journalled variant")
    args = parser.parse_args(argv)
    rng = random.Random(args.seed)
    text = STUDY.format(points=args.points, steps=args.steps, segments=args.segments,
                        values=[2.5e-7 + 1e-9 * k for k in range(VARIANTS)])
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        study = tmp / "study.toml"
        study.write_text(text)
        t0 = time.monotonic()  # the uninterrupted run, as the command line runs it
        done = subprocess.run(study_command(study, tmp / "reference"), capture_output=True,
                              env={**os.environ, "PYTHONPATH": str(ROOT)})
        wall = time.monotonic() - t0
        if done.returncode != 0:
            print(f"the uninterrupted study failed: {done.stderr.decode().strip()}")
            return 1
        table = StudyTable.read(tmp / "reference" / TABLE)
        per_variant = float(np.median(table["seconds"]))
        window = min(args.most_s, (VARIANTS - 3) * per_variant)
        # from the start: until the last three variants (figures and tables after them)
        low, high = ((1.0, max(1.0, wall - 3 * per_variant - 1.0)) if args.from_start
                     else (0.0, window))
        print(f"uninterrupted: {VARIANTS} variants in {wall:.1f} s, median {per_variant:.2f} s "
              f"a variant; signals {low:.2f} to {high:.2f} s after the "
              f"{'start' if args.from_start else 'first variant'}", flush=True)
        ok = 0
        for k in range(args.moments):
            sig = (signal.SIGINT, signal.SIGTERM)[k % 2]
            folder = tmp / f"m{k}"
            folder.mkdir()
            passed, line = one_moment(folder, study, sig, rng.uniform(low, high),
                                      table.without_timing(), args.from_start)
            ok += passed
            print(f"{'ok  ' if passed else 'FAIL'} {k + 1:2d}: {line}", flush=True)
    print(f"{ok} passed, {args.moments - ok} failed")
    return 0 if ok == args.moments else 1


if __name__ == "__main__":
    sys.exit(main())
