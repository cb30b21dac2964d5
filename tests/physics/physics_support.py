"""Helpers shared by the physics verification tests (scenes, runs, IPOPT log inspection)."""

from woven_nlp.scene import presets
from woven_nlp.loading.loadpath import build_problem, sweep

GLASS = presets.get("glass-case1")


def scene(base=GLASS, **values):
    """A preset with dotted overrides written as double underscores."""
    return base.with_values({k.replace("__", "."): v for k, v in values.items()})


def run(sc, loads=None):
    """(problem, result) of a scene; the problem is kept for evaluating expressions."""
    problem = build_problem(sc)
    return problem, sweep(sc, problem=problem, loads=loads)


#: The ledger configurations: (contact points, biaxial ratio, final warp load [N]).
LEDGER_CASES = [(pts, alpha, pmax) for pts in (1, 15) for alpha in (0.0, 1.0)
                for pmax in (20.0, -1.0)]
LEDGER_STEPS = (5, 10, 20)


class EvaluationLog:
    """Counts IPOPT's evaluation errors and non-finite iterates over every solve of a problem.

    IPOPT writes each trial point whose function values are NaN or inf as
    "Cutting back alpha due to evaluation error" (or fails at the start point);
    its iteration table would show nan/inf. The log file is rewritten at every
    solve, so it is read after each one.
    """

    PATTERN = r"evaluation error|\bnan\b|\binf\b|Invalid number"

    def __init__(self, path):
        self.path = path
        self.solves = 0
        self.errors = 0
        self.lines = []

    def options(self):
        return {"ipopt.output_file": str(self.path), "ipopt.file_print_level": 5}

    def attach(self, problem):
        import re

        solve = problem.solver.solve

        def counted(*args, **kwargs):
            sol = solve(*args, **kwargs)
            text = self.path.read_text(errors="replace")
            hits = [ln for ln in text.splitlines() if re.search(self.PATTERN, ln, re.I)]
            self.errors += len(hits)
            self.lines += hits[:3]
            self.solves += 1
            return sol

        problem.solver.solve = counted
        return problem


def counted_run(sc, log_path):
    """(problem, result, log) of a scene solved with IPOPT's log inspected after each solve.

    IPOPT alone (no active-set Newton fast path): what is inspected is IPOPT's
    iterates and its bound multipliers."""
    log = EvaluationLog(log_path)
    problem = log.attach(build_problem(sc, newton=False, **log.options()))
    return problem, sweep(sc, problem=problem), log
