"""``woven-nlp export``: the biaxial response map and a crash code's fabric material cards.

    woven-nlp export [scene] --format lsdyna|openradioss --thickness-m T
                     [--strain-max E] [--grid N] [--shear-data CSV]
                     [--density-kg-m3 RHO] --out DIR

writes ``fabric.k`` (LS-DYNA) or ``fabric.rad`` (OpenRadioss), ``biaxial-map.csv``,
``export.png`` and ``scene.toml`` (:mod:`woven_nlp.export`; docs/guides/export.md).
Every input is checked before the solver runs: a missing or non-positive
thickness, a strain range outside (0, 1), a shear file with the wrong columns, a
format that needs a shear curve and has none, all exit 2 with one line and write
nothing; so does a strain range that the fabric does not reach. The files are
one set: written under temporary names and renamed into place together once
all are complete, so that a failed run leaves the earlier files untouched.
"""

from __future__ import annotations

import math
import os
import secrets
import time
from contextlib import contextmanager
from pathlib import Path

from .cli_scene import EXIT_OK, InputError, add_scene_options, resolve_scene, save_figure
from .outputs import OutputError, check_folder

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
                   help="a measured shear curve: columns shear_angle_deg,shear_stress_Pa "
                        "(every format needs one)")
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


def cmd_export(args) -> int:
    scene = resolve_scene(args)
    out = check_folder(args.out)
    density = args.density_kg_m3
    if not (math.isfinite(density) and density >= 0):
        raise InputError(f"--density-kg-m3 must be a density >= 0 (got {density!r})")
    from .export import biaxial_map
    from .export.biaxial import check_arguments
    from .export.shear import read_shear, require

    check_arguments(args.strain_max, args.grid, args.thickness_m)
    shear = read_shear(args.shear_data) if args.shear_data else None
    law_name = ("LS-DYNA's *MAT_FABRIC_MAP and *MAT_FABRIC" if args.format == "lsdyna"
                else "OpenRadioss's /MAT/LAW158")
    require(shear, law_name, "SXY, LCAB" if args.format == "lsdyna" else "fct_ID3")
    t0 = time.perf_counter()
    fabric = biaxial_map(scene, args.thickness_m, args.strain_max, args.grid)
    law, notes = None, []
    if args.format == "lsdyna":
        from .export.lsdyna import deck_text

        deck = deck_text(fabric, shear, density)
    else:
        from .export.law158_fit import calibrate
        from .export.openradioss import rad_text

        cal = calibrate(fabric)
        law = cal.law
        deck = rad_text(fabric, cal, shear, density)
        notes = [f"LAW158 misfit, {name}: {err:.4g} Pa ({rel:.2%} of the curve's largest)"
                 for name, err, rel in cal.misfit]
    from .export.figure import plot_export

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
          f"{fabric.difference_jacobians} by differences); wall {time.perf_counter() - t0:.2f} s; "
          f"wrote {out}/{', '.join(names)}")
    for note in notes:
        print(f"note: {note}")
    for why in fabric.invalid():
        print(f"warning: points of the map are flagged (validity column of biaxial-map.csv): "
              f"{why}")
    if density == 0:
        print("note: no --density-kg-m3: the cards' density is 0; set it before a run")
    return EXIT_OK
