"""Measured curves for :func:`woven_nlp.fit`: CSV tables with units in the column names.

A table is either a fabric tensile curve or a yarn compression curve. Its
columns are named and scaled as in the sweep's CSV (SI, unit after the last
underscore), so a sweep's own ``sweep.csv`` is valid data:

* tensile: the load, ``load_warp_N`` (tension of one warp yarn), or
  ``force_warp_N`` (force on a sample pulled along the warp, with its
  ``sample_width_m``: load per yarn = force · warp_spacing / width); optional
  ``load_weft_N`` (the curve's biaxial ratio α = load_weft/load_warp, the
  same on every row; without it the scene's ``load.biaxial_ratio``); and per
  yarn family one measured deformation, the first present of ``du_<yarn>_m``
  (whole yarn of the scene, as the sweep reports it), ``strain_<yarn>``, or
  ``elongation_<yarn>_m`` over a ``gauge_length_m`` (strain = elongation /
  gauge length). The sweep's other columns are accepted and not used.
* compression (Kawabata, Eq. 19): ``force_N`` (contact force of one
  crossing) and ``compression_m``, with ``yarn = warp`` or ``weft`` in the
  header saying whose C and K the data are.

Header lines before the column names, ``# key = value``: ``yarn``,
``sample_width_m``, ``gauge_length_m``, ``noise_<column>`` (the standard
deviation of that column's measurement noise, in its unit); another single
word before ``=`` is an error. Other lines starting with ``#`` are comments. Every problem is a :class:`DataError`
whose one-line message names the file, and the row or column.
"""

from __future__ import annotations

import csv
import io
import math
import re
from dataclasses import dataclass, field
from pathlib import Path

from woven_nlp.scene.errors import read_text
from woven_nlp.results.sweep_result import COLUMNS

#: Columns read as loads; the first present is the curve's load.
LOAD_COLUMNS = ("load_warp_N", "force_warp_N", "force_N")
#: Measured deformation columns, in order of preference per yarn family.
TENSILE_OBSERVABLES = {"warp": ("du_warp_m", "strain_warp", "elongation_warp_m"),
                       "weft": ("du_weft_m", "strain_weft", "elongation_weft_m")}
COMPRESSION_COLUMNS = ("force_N", "compression_m")
HEADER_KEYS = ("yarn", "sample_width_m", "gauge_length_m")
_OWN = ("force_warp_N", "elongation_warp_m", "elongation_weft_m", *COMPRESSION_COLUMNS)
KNOWN_COLUMNS = tuple(dict.fromkeys((*COLUMNS, *_OWN)))


_IDENTIFIER = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
#: A plain decimal number, or nan/inf (refused as not finite where read): what Python's
#: float() accepts less the underscores a measured table never means ("1_0e1" is not 100).
_DECIMAL = re.compile(r"[+-]?((\d+(\.\d*)?|\.\d+)([eE][+-]?\d+)?|nan|inf|infinity)",
                      re.IGNORECASE)


class DataError(ValueError):
    """A measured table that cannot be used (one line naming what is wrong)."""


def _split_unit(name: str) -> tuple[str, str]:
    """``load_warp_N`` -> (``load_warp``, ``N``); a column whose last part is not one of the
    sweep's SI units (strains, crimps, counts, status, validity) has no unit."""
    base, _, unit = name.rpartition("_")
    return (base, unit) if base and unit in _SI_UNITS else (name, "")


_SI_UNITS = ("N", "m", "m2", "J", "s")


_BASES = {}
for _c in KNOWN_COLUMNS:
    _b, _u = _split_unit(_c)
    _BASES.setdefault(_b, _c)


def _check_column_name(name: str, source: str) -> None:
    if name in KNOWN_COLUMNS:
        return
    if name in _BASES:
        raise DataError(f"{source}: column {name!r} has no unit: expected {_BASES[name]!r}")
    base, _, unit = name.rpartition("_")
    if base in _BASES:
        raise DataError(f"{source}: column {name!r}: unknown unit {unit!r}, expected "
                        f"{_BASES[base]!r} (SI, as in the sweep's CSV)")
    raise DataError(f"{source}: unknown column {name!r}; a tensile curve has "
                    f"load_warp_N or force_warp_N and one of du_warp_m, strain_warp, "
                    f"elongation_warp_m (or the weft's); a compression curve force_N and "
                    f"compression_m")


@dataclass
class Curve:
    """One measured table: its loads and the measured columns at those loads.

    ``kind`` is ``"tensile"`` (``load`` = ``load_warp_N`` per yarn, or the
    sample force with ``sample_width_m``) or ``"compression"`` (``load`` =
    ``force_N``). ``measured`` maps a column name to its values, ``noise`` a
    column to its stated standard deviation (absent: estimated by the fit).
    """

    source: str
    kind: str
    load_column: str
    load: list[float]
    measured: dict[str, list[float]]
    noise: dict[str, float] = field(default_factory=dict)
    biaxial_ratio: float | None = None
    yarn: str | None = None
    sample_width_m: float | None = None
    gauge_length_m: float | None = None
    ignored: list[str] = field(default_factory=list)

    def __len__(self) -> int:
        return len(self.load)


def _positive_header(key: str, text: str, source: str) -> float:
    try:
        value = _decimal(text)
    except ValueError:
        raise DataError(f"{source}: header {key} = {text!r} is not a number") from None
    if not (math.isfinite(value) and value > 0.0):
        raise DataError(f"{source}: header {key} must be a positive number (got {text})")
    return value


def _header(lines: list[str], source: str) -> tuple[dict, dict, int]:
    """The ``# key = value`` lines before the column names: (meta, noise, first table line)."""
    meta, noise = {}, {}
    for i, line in enumerate(lines):
        stripped = line.strip()
        if not stripped:
            continue
        if not stripped.startswith("#"):
            return meta, noise, i
        body = stripped.lstrip("#").strip()
        key, _, value = (t.strip() for t in body.partition("="))
        if not _ or not _IDENTIFIER.fullmatch(key):
            continue  # a comment
        if key.startswith("noise_"):
            noise[key[len("noise_"):]] = _positive_header(key, value, source)
        elif key == "yarn":
            if value.strip("\"'") not in ("warp", "weft"):
                raise DataError(f"{source}: header yarn must be warp or weft (got {value!r})")
            meta["yarn"] = value.strip("\"'")
        elif key in HEADER_KEYS:
            meta[key] = _positive_header(key, value, source)
        else:
            raise DataError(f"{source}: unknown header key {key!r}; known: "
                            f"{', '.join(HEADER_KEYS)}, noise_<column>")
    return meta, noise, len(lines)


def _decimal(text: str) -> float:
    """float(text) of a plain decimal number (_DECIMAL), else ValueError."""
    if not _DECIMAL.fullmatch(text.strip()):
        raise ValueError(text)
    return float(text)


def _number(text: str, source: str, row: int, column: str) -> float:
    try:
        value = _decimal(text)
    except ValueError:
        raise DataError(f"{source}: row {row}, column {column}: {text!r} is not a number") \
            from None
    if not math.isfinite(value):
        raise DataError(f"{source}: row {row}, column {column}: {text} is not a finite number")
    return value


def parse_curve(text: str, source: str = "<data>", *, sample_width_m: float | None = None,
                gauge_length_m: float | None = None,
                noise: dict[str, float] | None = None) -> Curve:
    """Read one measured table (module docstring); keyword values override the header's."""
    lines = text.removeprefix("\ufeff").splitlines()  # a byte-order mark (Excel's CSV UTF-8)
    meta, header_noise, start = _header(lines, source)
    rows = [r for r in csv.reader(io.StringIO("\n".join(lines[start:]))) if any(c.strip() for c in r)]
    if not rows:
        raise DataError(f"{source}: empty: no column names and no data")
    names = [c.strip() for c in rows[0]]
    for name in names:
        _check_column_name(name, source)
    if len(set(names)) != len(names):
        raise DataError(f"{source}: a column name appears twice")
    body = rows[1:]
    if not body:
        raise DataError(f"{source}: no data rows below the column names")
    for k, r in enumerate(body, start=2):
        if len(r) != len(names):
            raise DataError(f"{source}: row {k} has {len(r)} cells, the header {len(names)}")
    idx = {n: i for i, n in enumerate(names)}

    def col(name):
        return [_number(r[idx[name]], source, k, name) for k, r in enumerate(body, start=2)]

    for key, value in (("sample_width_m", sample_width_m), ("gauge_length_m", gauge_length_m)):
        if value is not None:
            meta[key] = _positive_header(key, repr(value), source)
    load_column = next((c for c in LOAD_COLUMNS if c in idx), None)
    if load_column is None:
        raise DataError(f"{source}: no load column: give load_warp_N or force_warp_N "
                        "(tensile) or force_N (compression)")
    load = col(load_column)
    for k, v in enumerate(load, start=2):
        if v < 0.0:
            raise DataError(f"{source}: row {k}: negative {load_column} ({v})")
    for k in range(1, len(load)):
        if not load[k] > load[k - 1]:
            raise DataError(f"{source}: {load_column} is not increasing at row {k + 2} "
                            f"({load[k - 1]} then {load[k]})")
    curve = Curve(source=source, kind="compression" if load_column == "force_N" else "tensile",
                  load_column=load_column, load=load, measured={},
                  yarn=meta.get("yarn"), sample_width_m=meta.get("sample_width_m"),
                  gauge_length_m=meta.get("gauge_length_m"))
    if curve.kind == "compression":
        if "compression_m" not in idx:
            raise DataError(f"{source}: a compression curve (force_N) needs compression_m")
        if curve.yarn is None:
            raise DataError(f"{source}: a compression curve needs '# yarn = warp' or "
                            "'# yarn = weft' in its header (whose Kawabata C and K)")
        curve.measured["compression_m"] = col("compression_m")
    else:
        if load_column == "force_warp_N" and curve.sample_width_m is None:
            raise DataError(f"{source}: force_warp_N needs the sample's width: header "
                            "'# sample_width_m = ...' or --sample-width")
        for yarn, options in TENSILE_OBSERVABLES.items():
            present = [c for c in options if c in idx]
            if present:
                curve.measured[present[0]] = col(present[0])
                curve.ignored.extend(present[1:])
        if not curve.measured:
            raise DataError(f"{source}: no measured deformation: give du_warp_m, strain_warp "
                            "or elongation_warp_m (or the weft's)")
        if any(c.startswith("elongation_") for c in curve.measured) and \
                curve.gauge_length_m is None:
            raise DataError(f"{source}: elongation columns need '# gauge_length_m = ...'")
        if "load_weft_N" in idx:
            curve.biaxial_ratio = _biaxial_ratio(load, col("load_weft_N"), source)
    for name in header_noise:
        if name not in idx:
            raise DataError(f"{source}: header noise_{name}: no column {name!r}")
    for name, sigma in {**header_noise, **(noise or {})}.items():
        if name in curve.measured:
            curve.noise[name] = sigma
    return curve


def _biaxial_ratio(load_warp: list[float], load_weft: list[float], source: str) -> float:
    """α = load_weft / load_warp, the same on every loaded row (to 1e-9 of the largest load)."""
    loaded = [(w, f) for w, f in zip(load_warp, load_weft) if w > 0.0]
    if not loaded:
        raise DataError(f"{source}: load_warp_N is zero on every row")
    alpha = loaded[-1][1] / loaded[-1][0]
    top = max(max(load_warp), max(abs(f) for f in load_weft))
    for k, (w, f) in enumerate(zip(load_warp, load_weft), start=2):
        if f < 0.0:
            raise DataError(f"{source}: row {k}: negative load_weft_N ({f})")
        if abs(f - alpha * w) > 1e-9 * top:
            raise DataError(f"{source}: row {k}: load_weft_N/load_warp_N differs from the "
                            f"curve's ratio {alpha:g} (a fit needs a proportional load path)")
    return alpha


def read_curve(path: str | Path, **kwargs) -> Curve:
    """:func:`parse_curve` of a file (``DataError`` if it cannot be read)."""
    return parse_curve(read_text(path, "data file", DataError, "CSV"), str(path), **kwargs)
