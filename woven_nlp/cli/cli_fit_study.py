"""The ``fit`` and ``study`` verbs of the command line (:mod:`woven_nlp.cli.main`: options,
exit statuses, output sets)."""

from __future__ import annotations

import math
import shutil
import sys
import time
from pathlib import Path

from woven_nlp.cli.cli_scene import EXIT_OK, EXIT_STOPPED, InputError, resolve_scene, save_figure
from woven_nlp.results.outputs import OutputSet, check_folder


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
    from woven_nlp.fitting.fit_data import read_curve
    from woven_nlp.fitting.fitting import check_parameters, fit
    from woven_nlp.present.plotting import plot_fit
    from woven_nlp.scene.toml_text import dumps_toml

    if args.max_evaluations < 1:
        raise InputError(f"--max-evaluations must be >= 1 (got {args.max_evaluations})")
    scene = resolve_scene(args)
    params = check_parameters(scene, args.param)
    noise = _noise_options(args.noise)
    curves = [read_curve(path, sample_width_m=args.sample_width,
                         gauge_length_m=args.gauge_length) for path in args.data]
    out = check_folder(args.out)
    res = fit(scene, curves, params, noise=noise, max_evaluations=args.max_evaluations)
    state = ("fitted" if res.converged else
             f"BEST POINT SO FAR, the fit did not converge ({res.message})")
    header = (f"{state}: {', '.join(params)} to {', '.join(args.data)} by woven-nlp fit, "
              f"started from {scene.name}")
    args.output_set = OutputSet(out, ("fitted-scene.toml", "fit.csv", "correlation.csv",
                                      "singular_values.csv", "fit.png"))
    with args.output_set as files:
        files["fitted-scene.toml"].write_text(dumps_toml(res.scene.to_dict(), header),
                                              encoding="utf-8")
        res.to_csv(files["fit.csv"])
        res.correlation_to_csv(files["correlation.csv"])
        res.singular_values_to_csv(files["singular_values.csv"])
        save_figure(plot_fit(res), files["fit.png"])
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


def cmd_study(args) -> int:
    from woven_nlp.study import load_study, run_study
    from woven_nlp.study.figures import plot_scatter_matrix, plot_tornado
    from woven_nlp.study.outputs import scalar_names
    from woven_nlp.study.run import check_workers
    from woven_nlp.scene.schema import key_types

    check_workers(args.workers, "--workers")
    study = load_study(args.study)
    out = check_folder(args.out)
    last = [0.0]

    def progress(p):
        now = time.perf_counter()
        if args.quiet or (now - last[0] < 1.0 and p.done < p.total):
            return
        last[0] = now
        end = "\n" if p.done == p.total or not sys.stderr.isatty() else ""
        sys.stderr.write(f"\r  {p.line()} " + end)
        sys.stderr.flush()

    run = run_study(study, out, workers=args.workers, scheduler=args.scheduler,
                    progress=progress)
    if Path(args.study).resolve() != (out / "study.toml").resolve():
        shutil.copyfile(args.study, out / "study.toml")
    types = key_types()
    keys = [k for k in study.keys if types[k] in ("float", "int")]
    outputs = scalar_names(study.outputs)
    written = ["study.csv"] + (["curves.csv"] if study.outputs.curves else [])
    if keys and outputs:
        for name, plot in (("tornado.png", plot_tornado), ("scatter.png", plot_scatter_matrix)):
            save_figure(plot(run.table, keys, outputs), out / name)
            written.append(name)
    print(f"study: {len(run.table.rows)} variants ({run.computed} solved, {run.kept} kept "
          f"from an earlier run), {run.failed} failed or stopped; "
          f"{sum(run.builds.values())} builds on {len(run.builds)} workers; "
          f"wall {run.seconds:.2f} s; wrote {out}/{', '.join(written)}, scene.toml, study.toml")
    if run.failed:
        print(f"error: {run.failed} variants failed or stopped (see status and reason in "
              f"{out}/study.csv)", file=sys.stderr)
        return EXIT_STOPPED
    return EXIT_OK
