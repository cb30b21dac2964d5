"""Apply each of the slips the test suite once let through and run the tests meant to
catch it: every slip must be caught.

    python scripts/mutation_check.py            # every slip
    python scripts/mutation_check.py lhs fit-dof

Each slip is a textual patch of one line of the package (the text must occur once).
For each, the package and the tests are copied into a temporary folder, the patch is
applied there (never to this checkout) and the named tests run on the copy
(``pytest -x``); a slip is "caught" when they fail, "missed" when they pass. The
same tests are first run on the unpatched copy, which must pass. One line per slip,
then "N passed, M failed" (a missed slip or a failing baseline is a failure); exit
status 1 if any failed.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


@dataclass(frozen=True)
class Slip:
    name: str
    what: str
    path: str
    old: str
    new: str
    tests: tuple[str, ...]


SLIPS = (
    Slip("weave-rest-targets", "the weave rest targets with the warp and weft spacings swapped",
         "woven_nlp/solve/patch/weave_rest.py",
         "np.repeat([w.weft_spacing_m, w.warp_spacing_m], [n_wa, n_we])",
         "np.repeat([w.warp_spacing_m, w.weft_spacing_m], [n_wa, n_we])",
         ("tests/test_weave_spacings.py",)),
    Slip("repeat-w-patch", "W_patch of a repeat not scaled by its copies",
         "woven_nlp/solve/patch/weave_patch.py",
         "wp = self.copies * float(np.dot(", "wp = float(np.dot(",
         ("tests/test_weave_spacings.py::test_a_distributed_contact_repeat_counts_its_copies",)),
    Slip("patch-sens-warp-spacing", "the warp spacing's target derivative read from the "
         "wrong dimension of the patch", "woven_nlp/derivatives/patch_sensitivity.py",
         "targets[1, c] = k", "targets[1, c] = j",
         ("tests/test_patch_sensitivity.py::test_patch_derivatives_agree_with_central_"
          "differences_of_sweeps[weave.warp_spacing_m]",)),
    Slip("fit-dof", "the fit's t quantile with n - p - 1 degrees of freedom",
         "woven_nlp/fitting/fitting.py", "    dof = n - n_p\n", "    dof = n - n_p - 1\n",
         ("tests/test_formulas.py::test_estimated_noise_takes_t_with_n_minus_p_degrees_"
          "of_freedom",)),
    Slip("fit-one-sided", "a one-sided normal quantile for given noise",
         "woven_nlp/fitting/fit_stats.py", "stats.norm.ppf(0.975)", "stats.norm.ppf(0.95)",
         ("tests/test_formulas.py::test_given_noise_takes_the_two_sided_normal_quantile",)),
    Slip("fit-sigma-ddof", "the estimated sigma with ddof 0 (RSS / n)",
         "woven_nlp/fitting/fitting.py", "dof = len(b.data) * (1.0 - n_p / n)", "dof = len(b.data)",
         ("tests/test_formulas.py::test_estimated_noise_takes_t_with_n_minus_p_degrees_"
          "of_freedom",)),
    Slip("lhs", "Latin-hypercube strata not permuted (every key in the same order)",
         "woven_nlp/study/sampling.py", "u = (rng.permutation(n) + rng.random(n)) / n",
         "u = (np.arange(n) + rng.random(n)) / n",
         ("tests/test_formulas.py::test_latin_hypercube_strata_are_paired_by_a_random_"
          "permutation",)),
    Slip("strain-max-mean", "a patch's yarn_strain_max as the mean over its yarns",
         "woven_nlp/results/sweep_result.py", "strains.append(float(np.max(arc / rest - 1.0)))",
         "strains.append(float(np.mean(arc / rest - 1.0)))",
         ("tests/test_formulas.py::test_yarn_strain_max_is_the_largest_yarn_strain_not_"
          "the_mean",)),
    Slip("chain-history", "the compiled load chain's next chunk started from the wrong "
         "history (one increment back)", "woven_nlp/solve/cell/load_chain.py",
         "h_in[:] = h_out[(m - 1) * nz * self.points:m * nz * self.points]",
         "h_in[:] = h_out[(m - 2) * nz * self.points:(m - 1) * nz * self.points]",
         ("tests/test_load_chain.py::test_compiled_path_gives_the_rows_and_states_of_the_"
          "loop[punctual-three-chunks]",)),
)


def copy_tree(dest: Path) -> None:
    for name in ("woven_nlp", "tests"):
        shutil.copytree(ROOT / name, dest / name,
                        ignore=shutil.ignore_patterns("__pycache__", "*.pyc", "*.so"))
    for name in ("pyproject.toml",):
        shutil.copy2(ROOT / name, dest / name)


def run_tests(folder: Path, tests: tuple[str, ...]) -> tuple[bool, float]:
    """(passed?, seconds) of pytest -x on ``tests`` in ``folder``."""
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "pytest", "-q", "-x", "-p", "no:cacheprovider",
                           "-o", "addopts=",
                           *tests], cwd=folder, env={**os.environ, "PYTHONPATH": str(folder)},
                          capture_output=True, text=True)
    if proc.returncode not in (0, 1):  # 1: tests failed; anything else is no verdict
        raise RuntimeError(f"pytest exit {proc.returncode} on {tests}:\n{proc.stdout[-2000:]}"
                           f"{proc.stderr[-2000:]}")
    return proc.returncode == 0, time.perf_counter() - t0


def check(slip: Slip) -> tuple[bool, str]:
    with tempfile.TemporaryDirectory(prefix="woven-mutation-") as tmp:
        folder = Path(tmp)
        copy_tree(folder)
        baseline, t_base = run_tests(folder, slip.tests)
        if not baseline:
            return False, f"BASELINE FAILS ({', '.join(slip.tests)})"
        target = folder / slip.path
        text = target.read_text()
        if text.count(slip.old) != 1:
            return False, f"the slip's text occurs {text.count(slip.old)} times in {slip.path}"
        target.write_text(text.replace(slip.old, slip.new))
        passed, t_slip = run_tests(folder, slip.tests)
    verdict = "missed" if passed else "caught"
    return not passed, f"{verdict} ({t_base:.0f} s unpatched, {t_slip:.0f} s patched)"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("names", nargs="*", help="slips to check (default: all): "
                        + ", ".join(s.name for s in SLIPS))
    args = parser.parse_args(argv)
    chosen = [s for s in SLIPS if not args.names or s.name in args.names]
    unknown = set(args.names) - {s.name for s in SLIPS}
    if unknown:
        parser.error(f"unknown slip {sorted(unknown)[0]!r}")
    ok = 0
    for slip in chosen:
        caught, line = check(slip)
        ok += caught
        print(f"{slip.name:24s} {line}: {slip.what}", flush=True)
    print(f"{ok} passed, {len(chosen) - ok} failed")
    return 0 if ok == len(chosen) else 1


if __name__ == "__main__":
    sys.exit(main())
