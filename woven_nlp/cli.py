"""Command line: ``woven-nlp presets | sweep | sensitivity | fit`` (also ``python -m woven_nlp``).

Exit status: 0 success; 2 bad input (one line on stderr, nothing written);
3 the sweep stopped early (partial CSV of the converged increments written,
the message names the load that failed), or the fit stopped without
convergence (the best point so far written, named as such).
"""

from __future__ import annotations

import argparse
import importlib.util
import logging
import math
import os
import sys
import time
import tomllib
from pathlib import Path

from . import presets
from .scene import Scene, SceneError, load_scene

EXIT_OK, EXIT_BAD_INPUT, EXIT_STOPPED = 0, 2, 3


class InputError(Exception):
    """Bad input from the command line (reported as one line, exit 2)."""


def _parse_value(text: str):
    """A --set value read as a TOML value (bare words become strings)."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def add_scene_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("scene", nargs="?", help="scene file (TOML)")
    p.add_argument("--preset", help="a built-in scene (see `woven-nlp presets`)")
    p.add_argument("--contact-points", type=int, metavar="N", help="contact.points (NR; 1 = punctual)")
    p.add_argument("--load-max", type=float, metavar="P", help="load.warp_max_N")
    p.add_argument("--steps", type=int, metavar="K", help="load.steps")
    p.add_argument("--alpha", type=float, metavar="A", help="load.biaxial_ratio")
    p.add_argument("--segments", type=int, metavar="S", help="discretization.segments_per_half_wave")
    p.add_argument("--domain", metavar="KIND", help="domain.kind")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override any scene key by its dotted name (value read as TOML)")


def resolve_scene(args) -> Scene:
    if args.scene and args.preset:
        raise InputError("give a scene file or --preset, not both")
    if args.preset:
        scene = presets.get(args.preset)
    elif args.scene:
        scene = load_scene(args.scene)
    else:
        raise InputError("no scene: give a scene file or --preset NAME")
    overrides = {}
    for key, attr in (("contact.points", "contact_points"), ("load.warp_max_N", "load_max"),
                      ("load.steps", "steps"), ("load.biaxial_ratio", "alpha"),
                      ("discretization.segments_per_half_wave", "segments"),
                      ("domain.kind", "domain")):
        value = getattr(args, attr)
        if value is not None:
            overrides[key] = value
    for item in args.set:
        if "=" not in item:
            raise InputError(f"--set expects KEY=VALUE (got {item!r})")
        key, value = item.split("=", 1)
        overrides[key.strip()] = _parse_value(value.strip())
    return scene.with_values(overrides) if overrides else scene


def cmd_presets(args) -> int:
    for name in presets.names():
        print(f"{name:14s} {presets.description(name)}")
    return EXIT_OK


def cmd_sweep(args) -> int:
    from .plotting import plot_sweep
    from .loadpath import build_problem, sweep

    scene = resolve_scene(args)
    out = Path(args.out)
    t0 = time.perf_counter()
    problem = build_problem(scene)
    if args.explain:
        from .domains import explain

        print(explain(problem), flush=True)
    result = sweep(scene, progress=None if not args.quiet else False, problem=problem)
    out.mkdir(parents=True, exist_ok=True)
    scene.write(out / "scene.toml")
    result.to_csv(out / "sweep.csv")
    fig = plot_sweep(result)
    fig.savefig(out / "sweep.png", dpi=110)
    written = ["sweep.csv", "sweep.png", "scene.toml"] + _write_geometry(result, problem, out)
    if not args.quiet:
        print(result.table())
    wall = time.perf_counter() - t0
    print(f"{result.summary()}; wall {wall:.2f} s; wrote {out}/{', '.join(written)}")
    if not result.complete:
        print(f"error: sweep stopped early: {result.stopped}", file=sys.stderr)
        return EXIT_STOPPED
    return EXIT_OK


def _write_geometry(result, problem, out: Path) -> list[str]:
    """geometry.png (rest and last load) and, when meshio is installed, geometry.vtu."""
    from .geometry import centrelines, write_vtk
    from .plotting import plot_geometry

    rest, last = (centrelines(result, i, problem.model) for i in (0, -1))
    plot_geometry(rest, last).savefig(out / "geometry.png", dpi=110)
    if importlib.util.find_spec("meshio") is None:
        print("note: meshio is not installed (pip install 'woven_nlp[geometry]'): "
              "geometry.vtu not written", file=sys.stderr)
        return ["geometry.png"]
    write_vtk(out / "geometry.vtu", last, rest)
    return ["geometry.png", "geometry.vtu"]


def cmd_sensitivity(args) -> int:
    from .plotting import plot_sensitivity
    from .sensitivities import sensitivity

    scene = resolve_scene(args)
    out = Path(args.out)
    t0 = time.perf_counter()
    sens = sensitivity(scene, args.param, args.output or None)
    out.mkdir(parents=True, exist_ok=True)
    scene.write(out / "scene.toml")
    sens.to_csv(out / "sensitivity.csv")
    fig = plot_sensitivity(sens)
    fig.savefig(out / "sensitivity.png", dpi=110)
    flagged = sum(bool(f) for f in sens.flags)
    print(f"{sens.result.summary()}; derivatives of {len(sens.outputs)} columns in "
          f"{len(sens.params)} parameters in {sens.seconds_derivatives:.2f} s "
          f"(sweep {sens.seconds_sweep:.2f} s); {flagged} flagged increments; "
          f"wall {time.perf_counter() - t0:.2f} s; wrote {out}/sensitivity.csv, "
          "sensitivity.png, scene.toml")
    for note in sens.notes:
        print(f"note: {note}")
    if not sens.result.complete:
        print(f"error: sweep stopped early: {sens.result.stopped}", file=sys.stderr)
        return EXIT_STOPPED
    return EXIT_OK


def _write_files(out: Path, writers: dict) -> None:
    """Each file written to a hidden temporary name in ``out``, then all renamed into place
    (a reader never sees a half-written file; on an error none is renamed)."""
    out.mkdir(parents=True, exist_ok=True)
    done = {}
    try:
        for name, write in writers.items():
            tmp = out / f".{name}.tmp"
            write(tmp)
            done[name] = tmp
    except BaseException:
        for tmp in done.values():
            tmp.unlink(missing_ok=True)
        raise
    for name, tmp in done.items():
        os.replace(tmp, out / name)


def _noise_options(items) -> dict[str, float]:
    noise = {}
    for item in items:
        column, sep, value = item.partition("=")
        try:
            sigma = float(value)
        except ValueError:
            sigma = math.nan
        if not sep or not (math.isfinite(sigma) and sigma > 0):
            raise InputError(f"--noise expects COLUMN=SIGMA with SIGMA > 0 (got {item!r})")
        noise[column.strip()] = sigma
    return noise


def cmd_fit(args) -> int:
    from .fit_data import read_curve
    from .fitting import check_parameters, fit
    from .plotting import plot_fit
    from .scene import dumps_toml

    scene = resolve_scene(args)
    params = check_parameters(scene, args.param)
    noise = _noise_options(args.noise)
    curves = [read_curve(path, sample_width_m=args.sample_width,
                         gauge_length_m=args.gauge_length) for path in args.data]
    out = Path(args.out)
    res = fit(scene, curves, params, noise=noise, max_evaluations=args.max_evaluations)
    state = ("fitted" if res.converged else
             f"BEST POINT SO FAR, the fit did not converge ({res.message})")
    header = (f"{state}: {', '.join(params)} to {', '.join(args.data)} by woven-nlp fit, "
              f"started from {scene.name}")
    _write_files(out, {
        "fitted-scene.toml": lambda t: t.write_text(dumps_toml(res.scene.to_dict(), header)),
        "fit.csv": res.to_csv,
        "correlation.csv": res.correlation_to_csv,
        "singular_values.csv": res.singular_values_to_csv,
        "fit.png": lambda t: plot_fit(res).savefig(t, format="png", dpi=110),
    })
    print(res.table())
    s = res.stats
    print("singular values of the weighted Jacobian in ln p: "
          + ", ".join(f"{v:.4g}" for v in s.singular_values))
    for line in res.combinations():
        print(f"not determined by the data: {line}")
    for note in res.notes:
        print(f"note: {note}")
    print(f"{res.summary()}; wrote {out}/fitted-scene.toml, fit.csv, fit.png, "
          "correlation.csv, singular_values.csv")
    if not res.converged:
        print(f"error: the fit stopped without convergence: {res.message}; "
              f"{out}/fitted-scene.toml holds the best point so far", file=sys.stderr)
        return EXIT_STOPPED
    return EXIT_OK


class _OneLineParser(argparse.ArgumentParser):
    """argparse, but a usage error is one line on stderr and exit status 2."""

    def error(self, message):
        print(f"error: {self.prog}: {message}", file=sys.stderr)
        raise SystemExit(EXIT_BAD_INPUT)


def build_parser() -> argparse.ArgumentParser:
    parser = _OneLineParser(
        prog="woven-nlp",
        description="Plain-weave fabric under uniaxial and biaxial tension: "
                    "energy minimisation with Hertz contact and Kawabata compression.")
    parser.add_argument("-v", "--verbose", action="store_true", help="log progress and diagnostics")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_OneLineParser)
    p = sub.add_parser("presets", help="list the built-in scenes")
    p.set_defaults(func=cmd_presets)
    p = sub.add_parser("sweep", help="solve a load sweep; write CSV, figures, yarn "
                                     "centrelines (VTK) and resolved scene")
    add_scene_options(p)
    p.add_argument("--out", default="woven-out", metavar="DIR", help="output folder (default ./woven-out)")
    p.add_argument("--quiet", action="store_true", help="only the summary line")
    p.add_argument("--explain", action="store_true",
                   help="print the chosen domain, why, and the NLP size before solving")
    p.set_defaults(func=cmd_sweep)
    p = sub.add_parser("sensitivity", help="derivatives of the sweep's results in scene "
                                           "parameters; write CSV, figure and resolved scene")
    add_scene_options(p)
    p.add_argument("--param", action="append", required=True, metavar="KEY",
                   help="a real-valued scene key, e.g. warp.tensile_modulus_Pa (repeatable)")
    p.add_argument("--output", action="append", default=[], metavar="COLUMN",
                   help="a result column to differentiate (repeatable; default all)")
    p.add_argument("--out", default="woven-out", metavar="DIR", help="output folder (default ./woven-out)")
    p.set_defaults(func=cmd_sensitivity)
    p = sub.add_parser("fit", help="fit scene constants to measured curves; write the fitted "
                                   "scene, parameters with error bars and a figure")
    add_scene_options(p)
    p.add_argument("--data", action="append", required=True, metavar="FILE",
                   help="a measured curve, CSV with units in the column names (repeatable; "
                        "docs/guides/fitting.md)")
    p.add_argument("--param", action="append", required=True, metavar="KEY",
                   help="a scene constant to fit, e.g. warp.bending_stiffness_Nm2 (repeatable); "
                        "its scene value is the start")
    p.add_argument("--noise", action="append", default=[], metavar="COLUMN=SIGMA",
                   help="standard deviation of a measured column's noise, in its unit "
                        "(default: the data's header, else estimated from the residuals)")
    p.add_argument("--sample-width", type=float, metavar="M",
                   help="width of the sample for a force_warp_N column [m]")
    p.add_argument("--gauge-length", type=float, metavar="M",
                   help="gauge length for elongation columns [m]")
    p.add_argument("--max-evaluations", type=int, default=100, metavar="N",
                   help="model evaluations before the fit stops unconverged (default 100)")
    p.add_argument("--out", default="woven-out", metavar="DIR", help="output folder (default ./woven-out)")
    p.set_defaults(func=cmd_fit)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse already printed its one-line usage error
        return EXIT_BAD_INPUT if exc.code else EXIT_OK
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING,
                        format="%(levelname)s %(name)s: %(message)s")
    from .fit_data import DataError
    from .fitting import FitError
    from .loadpath import SweepError

    try:
        return args.func(args)
    except (SceneError, InputError, DataError, FitError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except SweepError as exc:
        print(f"error: the sweep could not start: {exc}", file=sys.stderr)
        return EXIT_STOPPED


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
