"""``woven-nlp export``: the biaxial response map and a crash code's fabric material cards.

    woven-nlp export [scene] --format lsdyna|openradioss --thickness-m T
                     [--strain-max E] [--grid N] [--shear-data CSV]
                     [--shear-angle-max-deg G] [--shear-steps K] [--shear-tension-N P]
                     [--density-kg-m3 RHO] --out DIR

writes ``fabric.k`` (LS-DYNA) or ``fabric.rad`` (OpenRadioss), ``biaxial-map.csv``,
``export.png`` and ``scene.toml`` (:mod:`woven_nlp.export`; docs/guides/export.md).
The shear curve is the measured one of ``--shear-data`` if given, else the model's
shear sweep when the scene gives μ (:mod:`woven_nlp.export.shear_model`), else none.
Every input is checked before the solver runs: a missing or non-positive
thickness, a strain range outside (0, 1), a shear file with the wrong columns, a
format that needs a shear curve and has none, all exit 2 with one line and write
nothing; so does a strain range that the fabric does not reach, and a model shear
path that stops before its last angle or does not increase strictly. The files are
one set: written under temporary names and renamed into place together once
all are complete, so that a failed run leaves the earlier files untouched.
"""

from __future__ import annotations

import dataclasses
import math
import os
import secrets
import time
from contextlib import contextmanager
from pathlib import Path

from woven_nlp.cli.cli_scene import (EXIT_OK, InputError, add_scene_options, resolve_scene,
    save_figure)
from woven_nlp.results.outputs import OutputError, check_folder

FORMATS = {"lsdyna": "fabric.k", "openradioss": "fabric.rad"}


def add_export_parser(sub) -> None:
    p = sub.add_parser("export", help="the biaxial response map and fabric material cards "
                                      "for LS-DYNA or OpenRadioss")
    add_scene_options(p)
    p.add_argument("--format", required=True, choices=sorted(FORMATS),
                   help="lsdyna: *MAT_FABRIC_MAP and *MAT_FABRIC (fabric.k); openradioss: "
                        "/MAT/LAW158 calibrated to the map (fabric.rad)")
    p.add_argument("--thickness-m", type=float, required=True, metavar="T",
                   help="fabric thickness [m]: stress = force per unit width / T")
    p.add_argument("--strain-max", type=float, default=0.05, metavar="E",
                   help="largest warp and weft strain of the map (default 0.05)")
    p.add_argument("--grid", type=int, default=5, metavar="N",
                   help="strains per family, N x N points from 0 to E (default 5)")
    p.add_argument("--shear-data", metavar="CSV",
                   help="a measured shear curve: columns shear_angle_deg,shear_stress_Pa; "
                        "it wins over the model's (every format needs one: without it the "
                        "model's shear sweep, which needs contact.friction_coefficient)")
    p.add_argument("--shear-angle-max-deg", type=float, metavar="G",
                   help="the model's shear curve up to G degrees (default: "
                        "|load.shear_angle_max_deg|, else 25)")
    p.add_argument("--shear-steps", type=int, metavar="K",
                   help="in K steps (default: load.shear_steps with the scene's angle, "
                        "else steps of 2.5 degrees)")
    p.add_argument("--shear-tension-N", type=float, default=0.0, metavar="P",
                   help="shear the fabric at a tension of P per yarn in both families "
                        "(default 0: the load-free fabric)")
    p.add_argument("--density-kg-m3", type=float, default=0.0, metavar="RHO",
                   help="the fabric's density for the material cards (default: not given, "
                        "written as 0 with a note)")
    p.add_argument("--out", default="export-out", metavar="DIR",
                   help="output folder (default ./export-out)")
    p.set_defaults(func=cmd_export)


@contextmanager
def _file_set(folder: Path, names):
    """Temporary paths in ``folder`` for ``names``, renamed into place together when the
    block ends without an error (else removed: the earlier files stay)."""
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"--out {str(folder)!r} cannot be made: {exc.strerror}") from None
    token = secrets.token_hex(4)
    temp = {n: folder / f".{Path(n).stem}.tmp-{token}{Path(n).suffix}" for n in names}
    try:
        yield temp
        missing = [n for n in names if not temp[n].exists()]
        if missing:
            raise OutputError(f"{missing[0]} was not written")
    except BaseException:
        for p in temp.values():
            p.unlink(missing_ok=True)
        raise
    for n in names:
        os.replace(temp[n], folder / n)


def _shear_curve(args, scene):
    """(the shear curve, the model's sweep seconds or 0, notes): ``--shear-data`` if given
    (it wins), else the model's shear sweep if the scene gives μ, else the refusal."""
    from woven_nlp.export.shear import read_shear, require
    from woven_nlp.export.shear_model import check_increasing, model_curve, wanted

    path = {"angle_max_deg": args.shear_angle_max_deg, "steps": args.shear_steps,
            "pretension_N": args.shear_tension_N}
    if args.shear_data:
        notes = ["the measured curve of --shear-data wins over the model's shear sweep "
                 "(the scene gives contact.friction_coefficient)"] if wanted(scene) else []
        shear = read_shear(args.shear_data)
        if notes:
            shear = dataclasses.replace(shear, notes=tuple(notes))
        return shear, 0.0, notes
    law_name = ("LS-DYNA's *MAT_FABRIC_MAP and *MAT_FABRIC" if args.format == "lsdyna"
                else "OpenRadioss's /MAT/LAW158")
    if not wanted(scene):
        require(None, law_name, "SXY, LCAB" if args.format == "lsdyna" else "fct_ID3")
    shear, seconds = model_curve(scene, args.thickness_m, **path)
    check_increasing(shear, args.format)
    flagged = [f"warning: a row of the model's shear curve is {n}" for n in shear.notes
               if n.startswith("flagged ")]
    return shear, seconds, [f"the shear curve is the model's: {shear.notes[0]}", *flagged]


def cmd_export(args) -> int:
    scene = resolve_scene(args)
    out = check_folder(args.out)
    density = args.density_kg_m3
    if not (math.isfinite(density) and density >= 0):
        raise InputError(f"--density-kg-m3 must be a density >= 0 (got {density!r})")
    from woven_nlp.export import biaxial_map
    from woven_nlp.export.biaxial import check_arguments

    check_arguments(args.strain_max, args.grid, args.thickness_m)
    t0 = time.perf_counter()
    shear, shear_seconds, notes = _shear_curve(args, scene)
    fabric = biaxial_map(scene, args.thickness_m, args.strain_max, args.grid)
    law = None
    if args.format == "lsdyna":
        from woven_nlp.export.lsdyna import deck_text

        deck = deck_text(fabric, shear, density)
    else:
        from woven_nlp.export.law158_fit import calibrate
        from woven_nlp.export.openradioss import rad_text

        cal = calibrate(fabric)
        law = cal.law
        deck = rad_text(fabric, cal, shear, density)
        notes += [f"LAW158 misfit, {name}: {err:.4g} Pa ({rel:.2%} of the curve's largest)"
                  for name, err, rel in cal.misfit]
    from woven_nlp.export.figure import plot_export

    fig = plot_export(fabric, law, f"{scene.name}: {args.format} export")
    names = [FORMATS[args.format], "biaxial-map.csv", "export.png", "scene.toml"]
    with _file_set(out, names) as files:
        files[names[0]].write_text(deck, encoding="utf-8")
        fabric.to_csv(files["biaxial-map.csv"])
        save_figure(fig, files["export.png"])
        scene.write(files["scene.toml"])
    reached = sum(r["status"] in ("converged", "rest") for r in fabric.rows)
    print(f"{scene.name}: biaxial map of {reached}/{len(fabric.rows)} points reached in "
          f"{fabric.seconds:.2f} s ({fabric.exact_jacobians} exact Jacobians, "
          f"{fabric.difference_jacobians} by differences); "
          + (f"the model's shear curve in {shear_seconds:.2f} s; " if shear_seconds else "")
          + f"wall {time.perf_counter() - t0:.2f} s; wrote {out}/{', '.join(names)}")
    for note in notes:
        print(note if note.startswith("warning: ") else f"note: {note}")
    for why in fabric.invalid():
        print(f"warning: points of the map are flagged (validity column of biaxial-map.csv): "
              f"{why}")
    if density == 0:
        print("note: no --density-kg-m3: the cards' density is 0; set it before a run")
    return EXIT_OK
