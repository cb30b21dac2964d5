"""The study file: a base scene, its variations and the outputs to keep (TOML).

::

    [study]
    scene = "glass-case1"        # a preset name or a scene file (relative to this file)
    method = "grid"              # grid | lhs | monte-carlo | table
    samples = 64                 # lhs and monte-carlo
    seed = 1                     # numpy Generator seed (lhs, monte-carlo); default 0
    # table = "variants.csv"     # method = "table": one variant per row, dotted keys as header
    # chunk = 8                  # variants per task (default: about four tasks per worker)

    [set]                        # fixed overrides of the base scene
    "contact.points" = 1

    [vary]                       # scene keys by their dotted names, in the key's units
    "warp.bending_stiffness_Nm2" = { values = [2.5e-7, 3.1e-7, 3.7e-7] }
    "weave.weft_spacing_m" = { distribution = "normal", mean = 1.375e-3, std = 2e-5 }
    # { distribution = "uniform", low = ..., high = ... }
    # { distribution = "lognormal", mean = ..., std = ... }   (of the quantity itself)

    [outputs]
    columns = ["du_warp_m", "reaction_N"]
    at_load_N = [5.0, 20.0]      # scalar outputs, named like du_warp_m@20N
    stiffness = ["secant", "tangent"]   # warp stiffness at each load, N/m
    rest_crimp = true            # rest_crimp_warp, rest_crimp_weft
    curves = true                # whole curves of the columns in curves.csv

In a grid a distribution contributes three levels, mean − std, mean, mean + std
(uniform: low, midpoint, high). Every problem is a :class:`StudyError` whose
one-line message names the field, e.g. ``vary."weave.weft_spacing_m".std must
be > 0 (got -2e-05)``.
"""

from __future__ import annotations

import csv
import difflib
import io
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from woven_nlp.scene import presets, weaves
from woven_nlp.results.sweep_result import COLUMNS
from woven_nlp.scene.errors import read_text
from woven_nlp.scene.schema import DOMAIN_KINDS, Scene, SceneError, key_types, load_scene

METHODS = ("grid", "lhs", "monte-carlo", "table")
DISTRIBUTIONS = {"uniform": ("low", "high"), "normal": ("mean", "std"),
                 "lognormal": ("mean", "std")}
STIFFNESSES = ("secant", "tangent")
#: The most variants a study makes (a grid's product of levels, samples, a table's rows):
#: some days of one core at the fastest variants, and the memory of their rows bounded.
MAX_VARIANTS = 1_000_000
#: Result columns a study can keep (the numbers of SweepResult, not its status).
OUTPUT_COLUMNS = tuple(c for c in COLUMNS if c != "status")
_TABLES = {
    "study": ("scene", "method", "samples", "seed", "table", "chunk"),
    "set": None, "vary": None,
    "outputs": ("columns", "at_load_N", "stiffness", "rest_crimp", "curves"),
}


class StudyError(ValueError):
    """A study that cannot be run: the message names the offending field."""


@dataclass(frozen=True)
class Variation:
    """One varied scene key: explicit ``values``, or a distribution and its parameters."""

    key: str
    values: tuple = ()
    distribution: str | None = None
    low: float | None = None
    high: float | None = None
    mean: float | None = None
    std: float | None = None

    def grid_levels(self) -> tuple:
        """The values this key takes in a grid (module docstring)."""
        if self.distribution is None:
            return self.values
        if self.distribution == "uniform":
            return (self.low, 0.5 * (self.low + self.high), self.high)
        return (self.mean - self.std, self.mean, self.mean + self.std)


@dataclass(frozen=True)
class Outputs:
    columns: tuple[str, ...] = ("du_warp_m", "reaction_N")
    at_load_N: tuple[float, ...] = ()
    stiffness: tuple[str, ...] = ()
    rest_crimp: bool = True
    curves: bool = True


@dataclass(frozen=True)
class Study:
    scene: Scene                 # the base scene with [set] applied
    method: str
    vary: tuple[Variation, ...]
    outputs: Outputs
    samples: int | None = None
    seed: int = 0
    table: tuple[dict, ...] | None = None
    chunk: int | None = None
    source: str = "<string>"

    @property
    def keys(self) -> tuple[str, ...]:
        """The varied keys, in file order (the table's header for method = "table")."""
        if self.table is not None:
            return tuple(self.table[0]) if self.table else ()
        return tuple(v.key for v in self.vary)


def _suggest(word: str, options) -> str:
    near = difflib.get_close_matches(word, list(options), n=1, cutoff=0.5)
    return f" (did you mean {near[0]!r}?)" if near else ""


def _number(field: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise StudyError(f"{field} must be a finite number (got {value!r})")
    return float(value)


def _scene_key(field: str, key: str, types: dict[str, str]) -> str:
    """A dotted scene key that can take a scalar value, or a StudyError."""
    if key not in types:
        raise StudyError(f"{field}: unknown scene key {key!r}{_suggest(key, types)}")
    if key == "name" or types[key].startswith("tuple"):
        raise StudyError(f"{field}: {key!r} cannot be varied or set by a study")
    return key


def _check_type(field: str, value: Any, kind: str, key: str = "") -> None:
    """A value of the key's type (a bad value, e.g. a spacing below the diameter, is a
    failed variant; a value of the wrong type, NaN or infinity, or a word the key does
    not know, e.g. a misspelt domain.kind, is a bad study file)."""
    checks = {"float": isinstance(value, (int, float)) and not isinstance(value, bool),
              "int": isinstance(value, int) and not isinstance(value, bool),
              "bool": isinstance(value, bool), "str": isinstance(value, str)}
    if not checks.get(kind, True):  # a key of another type: the scene checks its value
        raise StudyError(f"{field} must be {'a number' if kind == 'float' else f'of type {kind}'} "
                         f"(got {value!r})")
    if kind == "float" and not math.isfinite(value):
        raise StudyError(f"{field} must be a finite number (got {value!r})")
    if key == "domain.kind" and value not in DOMAIN_KINDS:
        raise StudyError(f"{field}: unknown domain.kind {value!r}; known: "
                         f"{', '.join(DOMAIN_KINDS)}{_suggest(str(value), DOMAIN_KINDS)}")
    if key == "weave.pattern" and isinstance(value, str):
        try:
            weaves.pattern_matrix(value)
        except SceneError as exc:
            raise StudyError(f"{field}: {exc}") from None


def _variation(key: str, spec: Any, types: dict[str, str]) -> Variation:
    field = f'vary."{key}"'
    _scene_key("[vary]", key, types)
    if not isinstance(spec, dict):
        raise StudyError(f"{field} must be a table like {{ values = [...] }} or "
                         f"{{ distribution = \"normal\", mean = ..., std = ... }} (got {spec!r})")
    if "values" in spec:
        extra = set(spec) - {"values"}
        if extra:
            raise StudyError(f"{field}: unknown key {sorted(extra)[0]!r} beside 'values'")
        values = spec["values"]
        if not isinstance(values, list):
            raise StudyError(f"{field}.values must be a list (got {values!r})")
        if not values:
            raise StudyError(f"{field}.values is empty: a grid needs at least one value")
        for i, v in enumerate(values):
            _check_type(f"{field}.values[{i}]", v, types[key], key)
        return Variation(key, values=tuple(values))
    if "distribution" not in spec:
        raise StudyError(f"{field} needs 'values' or 'distribution'")
    dist = spec["distribution"]
    if dist not in DISTRIBUTIONS:
        raise StudyError(f"{field}.distribution: unknown distribution {dist!r}; known: "
                         f"{', '.join(DISTRIBUTIONS)}{_suggest(str(dist), DISTRIBUTIONS)}")
    if types[key] != "float":
        raise StudyError(f"{field}: a distribution needs a real-valued key ({key} is {types[key]})")
    names = DISTRIBUTIONS[dist]
    for k in spec:
        if k not in ("distribution", *names):
            raise StudyError(f"{field}: unknown key {k!r} for a {dist} distribution "
                             f"(it takes {', '.join(names)})")
    for k in names:
        if k not in spec:
            raise StudyError(f"{field}.{k} is missing (a {dist} distribution needs "
                             f"{' and '.join(names)})")
    a, b = (_number(f"{field}.{k}", spec[k]) for k in names)
    if dist == "uniform":
        if not b > a:
            raise StudyError(f"{field}.high must be > low (got low = {a!r}, high = {b!r})")
        return Variation(key, distribution=dist, low=a, high=b)
    if not b > 0:
        raise StudyError(f"{field}.std must be > 0 (got {b!r})")
    if dist == "lognormal" and not a > 0:
        raise StudyError(f"{field}.mean must be > 0 for a lognormal distribution (got {a!r})")
    return Variation(key, distribution=dist, mean=a, std=b)


def _unique(field: str, names: list) -> None:
    """No name twice (a table's header names each column once)."""
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise StudyError(f"{field} names {twice[0]!r} twice (each output once)")


def _outputs(spec: Any) -> Outputs:
    if not isinstance(spec, dict):
        raise StudyError(f"[outputs] must be a table (got {spec!r})")
    columns = spec.get("columns", list(Outputs.columns))
    if not isinstance(columns, list) or not columns:
        raise StudyError(f"outputs.columns must be a non-empty list of result columns (got {columns!r})")
    for c in columns:
        if c not in OUTPUT_COLUMNS:
            raise StudyError(f"outputs.columns: unknown column {c!r}{_suggest(str(c), OUTPUT_COLUMNS)}")
    _unique("outputs.columns", columns)
    loads = spec.get("at_load_N", [])
    if not isinstance(loads, list):
        raise StudyError(f"outputs.at_load_N must be a list of loads in N (got {loads!r})")
    loads = [_number(f"outputs.at_load_N[{i}]", v) for i, v in enumerate(loads)]
    if any(v == 0.0 for v in loads):
        raise StudyError("outputs.at_load_N: a load must be nonzero (the rest state is "
                         "kept by rest_crimp)")
    if len({f"{v:g}" for v in loads}) != len(loads):
        raise StudyError(f"outputs.at_load_N has repeated loads (got {loads!r})")
    if len({v > 0 for v in loads}) > 1:
        raise StudyError("outputs.at_load_N: loads must all have one sign (one load path)")
    stiffness = spec.get("stiffness", [])
    if not isinstance(stiffness, list):
        raise StudyError(f"outputs.stiffness must be a list (got {stiffness!r})")
    for s in stiffness:
        if s not in STIFFNESSES:
            raise StudyError(f"outputs.stiffness: unknown stiffness {s!r}; known: secant, tangent")
    _unique("outputs.stiffness", stiffness)
    if stiffness and not loads:
        raise StudyError("outputs.stiffness needs outputs.at_load_N (the loads to take it at)")
    flags = {}
    for k in ("rest_crimp", "curves"):
        flags[k] = spec.get(k, getattr(Outputs, k))
        if not isinstance(flags[k], bool):
            raise StudyError(f"outputs.{k} must be true or false (got {flags[k]!r})")
    return Outputs(tuple(columns), tuple(loads), tuple(stiffness), **flags)


def _base_scene(name: Any, folder: Path) -> Scene:
    if not isinstance(name, str) or not name:
        raise StudyError(f"study.scene must be a preset name or a scene file (got {name!r})")
    if name in presets.names():
        return presets.get(name)
    path = folder / name
    if not path.exists():
        raise StudyError(f"study.scene: {name!r} is neither a preset ({', '.join(presets.names())}) "
                         f"nor a scene file")
    try:
        return load_scene(path)
    except SceneError as exc:
        raise StudyError(f"study.scene: {exc}") from None


def _read_table(name: Any, folder: Path, types: dict[str, str]) -> tuple[dict, ...]:
    """The explicit variants of a CSV file: a header of dotted keys, a row per variant,
    each cell a TOML value (a number, true/false, or a quoted string)."""
    if not isinstance(name, str):
        raise StudyError(f"study.table must be a CSV file name (got {name!r})")
    text = read_text(folder / name, "study.table", StudyError, "CSV")
    rows = []
    try:
        for row in csv.reader(io.StringIO(text, newline=""), strict=True):
            rows.append(row)
            if len(rows) > MAX_VARIANTS + 1:
                raise StudyError(f"study.table: {name!r} has over {MAX_VARIANTS:_} variants, "
                                 "the most a study makes")
    except csv.Error as exc:
        raise StudyError(f"study.table: {name!r} is not a valid CSV file: {exc}") from None
    if len(rows) < 2:
        raise StudyError(f"study.table: {name!r} needs a header and at least one variant")
    header = [_scene_key(f"study.table {name!r} header", k.strip(), types) for k in rows[0]]
    if len(set(header)) != len(header):
        raise StudyError(f"study.table: {name!r} has a repeated column")
    variants = []
    for line, row in enumerate(rows[1:], start=2):
        if len(row) != len(header):
            raise StudyError(f"study.table: {name!r} line {line} has {len(row)} cells, "
                             f"the header {len(header)}")
        values = {}
        for key, cell in zip(header, row):
            field = f"study.table {name!r} line {line}, {key}"
            try:
                if "_" in cell and not cell.strip().startswith(('"', "'")):
                    raise tomllib.TOMLDecodeError  # 1_0e1: a digit lost, not 100
                values[key] = tomllib.loads(f"v = {cell.strip()}")["v"]
            except tomllib.TOMLDecodeError:
                raise StudyError(f"{field}: {cell!r} is not a number, true/false or a "
                                 "quoted string") from None
            _check_type(field, values[key], types[key], key)
        variants.append(values)
    return tuple(variants)


def loads_study(text: str, source: str = "<string>", folder: str | Path = ".") -> Study:
    """A Study from the text of a study file (module docstring); ``folder`` resolves
    the scene file and the table named in it."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise StudyError(f"{source}: malformed TOML: {exc}") from None
    folder = Path(folder)
    for table in data:
        if table not in _TABLES:
            raise StudyError(f"unknown table [{table}]{_suggest(table, _TABLES)}")
    for table, allowed in _TABLES.items():
        if allowed is None or table not in data:
            continue
        if not isinstance(data[table], dict):
            raise StudyError(f"[{table}] must be a table")
        for key in data[table]:
            if key not in allowed:
                raise StudyError(f"unknown key '{table}.{key}'"
                                 f"{_suggest(f'{table}.{key}', [f'{table}.{k}' for k in allowed])}")
    head = data.get("study")
    if head is None or "scene" not in head:
        raise StudyError("study.scene is missing: a preset name or a scene file")
    types = key_types()
    base = _base_scene(head["scene"], folder)
    fixed = data.get("set", {})
    for key in fixed:
        _scene_key("[set]", key, types)
    try:
        base = base.with_values(fixed)
    except SceneError as exc:
        raise StudyError(f"[set]: {exc}") from None
    method = head.get("method", "grid")
    if method not in METHODS:
        raise StudyError(f"study.method: unknown method {method!r}; known: {', '.join(METHODS)}"
                         f"{_suggest(str(method), METHODS)}")
    seed = head.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise StudyError(f"study.seed must be an integer >= 0 (got {seed!r})")
    samples = head.get("samples")
    if method in ("lhs", "monte-carlo"):
        if samples is None:
            raise StudyError(f"study.samples is missing: method {method!r} needs a sample count")
        if (isinstance(samples, bool) or not isinstance(samples, int)
                or not 0 < samples <= MAX_VARIANTS):
            raise StudyError(f"study.samples must be an integer from 1 to {MAX_VARIANTS:_} "
                             f"(got {samples!r})")
    chunk = head.get("chunk")
    if chunk is not None and (isinstance(chunk, bool) or not isinstance(chunk, int) or chunk <= 0):
        raise StudyError(f"study.chunk must be an integer > 0 (got {chunk!r})")
    vary_spec = data.get("vary", {})
    if not isinstance(vary_spec, dict):
        raise StudyError("[vary] must be a table")
    vary = tuple(_variation(k, v, types) for k, v in vary_spec.items())
    for v in vary:
        if v.key in fixed:
            raise StudyError(f'vary."{v.key}": the key is also fixed in [set]')
    table = None
    if method == "table":
        if "table" not in head:
            raise StudyError("study.table is missing: method 'table' needs a CSV file of variants")
        if vary:
            raise StudyError("[vary] is not used with method 'table' (the table lists the variants)")
        table = _read_table(head["table"], folder, types)
        for key in table[0]:
            if key in fixed:
                raise StudyError(f"study.table: {key!r} is also fixed in [set]")
    elif "table" in head:
        raise StudyError(f"study.table is only read with method 'table' (method is {method!r})")
    elif not vary:
        raise StudyError("[vary] is empty: a study needs at least one varied key")
    elif method == "grid":
        size = math.prod(len(v.grid_levels()) for v in vary)
        if size > MAX_VARIANTS:
            raise StudyError(f"[vary]: the grid has {size:_} variants (the product of the keys' "
                             f"levels), over the {MAX_VARIANTS:_} a study makes")
    outputs = _outputs(data.get("outputs", {}))
    return Study(scene=base, method=method, vary=vary, outputs=outputs,
                 samples=samples if method in ("lhs", "monte-carlo") else None, seed=seed,
                 table=table, chunk=chunk, source=source)


def load_study(path: str | Path) -> Study:
    """Read a study file (module docstring)."""
    path = Path(path)
    return loads_study(read_text(path, "study file", StudyError, "TOML"), source=str(path),
                       folder=path.parent)
