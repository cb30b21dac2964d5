"""The scene: what fabric, what contact model, what load path, what discretisation.

A scene is a tree of frozen dataclasses, validated when it is made, read
from and written to a flat TOML schema (units in the key names, SI
throughout; docs/model.md §1, §3, §5, §7)::

    name = "glass-case1"
    [warp]                       # [weft] has the same keys
    diameter_m = 0.58e-3
    tensile_modulus_Pa = 1.9e9
    bending_stiffness_Nm2 = 3.1e-7
    transverse_modulus_Pa = 1.82e9
    poisson_ratio = 0.8
    kawabata_C_m = 0.3e-6
    kawabata_K_m_per_N = 2.32e-3
    [weave]
    warp_spacing_m = 1.375e-3    # distance between neighbouring warp yarns
    weft_spacing_m = 1.375e-3
    warp_count = 16
    weft_count = 16
    pattern = "plain"            # optional: twill-n/m | basket-2/2 | satin-5 | satin-8 |
                                 # a 0/1 matrix, rows = warps, columns = wefts (weaves.py)
    [contact]
    points = 15                  # NR; 1 = punctual
    compression = true           # false: rigid sections
    [load]
    warp_max_N = 20.0            # tension per warp yarn at the last increment
    steps = 50
    biaxial_ratio = 0.0          # alpha = P_weft / P_warp
    # warp_factors = [...]       # optional, one per warp (default all 1)
    # weft_factors = [...]       # optional, one per weft
    [discretization]
    segments_per_half_wave = 12
    [domain]
    kind = "auto"                # auto | unit-cell | periodic-patch | finite-patch

Every problem is reported as a :class:`SceneError` whose message names the
dotted key, e.g. ``warp.diameter_m must be > 0 (got -0.00058)``.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

from woven_nlp.scene import shear_scene, weaves
from woven_nlp.scene.errors import SceneError, read_text
from woven_nlp.scene.limits import limit_problem
from woven_nlp.scene.toml_text import dumps_toml

DOMAIN_KINDS = ("auto", "unit-cell", "periodic-patch", "finite-patch")


@dataclass(frozen=True)
class Yarn:
    """One yarn family (all warps, or all wefts): section, stiffnesses, Kawabata law."""

    diameter_m: float
    tensile_modulus_Pa: float
    bending_stiffness_Nm2: float
    transverse_modulus_Pa: float
    poisson_ratio: float
    kawabata_C_m: float
    kawabata_K_m_per_N: float
    width_m: float | None = None  # the shear keys (woven_nlp.scene.shear_scene)
    lateral_C_m: float | None = None
    lateral_K_m_per_N: float | None = None

    @property
    def radius_m(self) -> float:
        return 0.5 * self.diameter_m

    @property
    def axial_stiffness_N(self) -> float:
        """EA = E_L · π D² / 4."""
        return self.tensile_modulus_Pa * math.pi * self.diameter_m**2 / 4.0


@dataclass(frozen=True)
class Weave:
    """A single-layer weave: spacings, yarn counts and the interlacing pattern (a name or
    a 0/1 matrix, :mod:`woven_nlp.scene.weaves`; "plain": warp k over weft j when j + k is even)."""

    warp_spacing_m: float
    weft_spacing_m: float
    warp_count: int
    weft_count: int
    pattern: str | tuple[tuple[int, ...], ...] = "plain"

    @property
    def warp_length_m(self) -> float:
        """Projected length of one warp of the scene: weft_count · weft_spacing."""
        return self.weft_count * self.weft_spacing_m

    @property
    def weft_length_m(self) -> float:
        return self.warp_count * self.warp_spacing_m


@dataclass(frozen=True)
class Contact:
    points: int
    compression: bool
    friction_coefficient: float | None = None  # the shear keys (woven_nlp.scene.shear_scene)
    lateral_friction_coefficient: float | None = None

    @property
    def punctual(self) -> bool:
        return self.points == 1


@dataclass(frozen=True)
class Load:
    warp_max_N: float
    steps: int
    biaxial_ratio: float
    warp_factors: tuple[float, ...] | None = None
    weft_factors: tuple[float, ...] | None = None
    shear_angle_max_deg: float | None = None  # the shear keys (woven_nlp.scene.shear_scene)
    shear_steps: int | None = None
    shear_return: bool | None = None

    @property
    def uniform(self) -> bool:
        return all(
            f is None or all(x == 1.0 for x in f) for f in (self.warp_factors, self.weft_factors)
        )


@dataclass(frozen=True)
class Discretization:
    segments_per_half_wave: int


@dataclass(frozen=True)
class Domain:
    kind: str


@dataclass(frozen=True)
class Scene:
    """One computation: yarns, weave, contact model, load path, discretisation and domain.

    Frozen and validated when made (:class:`SceneError` names the bad key); the
    tables are those of the TOML schema of this module's docstring, read with
    :func:`load_scene` / :func:`loads_scene` and written with :meth:`to_toml` /
    :meth:`write`. :meth:`with_values` gives a validated copy with values replaced
    by dotted key."""

    name: str
    warp: Yarn
    weft: Yarn
    weave: Weave
    contact: Contact
    load: Load
    discretization: Discretization
    domain: Domain
    shear_test: shear_scene.ShearTest = shear_scene.ShearTest()

    def __post_init__(self) -> None:
        _validate(self)

    def to_dict(self) -> dict[str, Any]:
        """The nested mapping of the TOML schema (optional keys left out when unset)."""
        out: dict[str, Any] = {"name": self.name}
        for table, cls in _TABLES.items():
            values = {}
            for f in dataclasses.fields(cls):
                v = getattr(getattr(self, table), f.name)
                if v is None:
                    continue
                if isinstance(v, tuple):
                    v = [list(r) if isinstance(r, tuple) else r for r in v]
                values[f.name] = v
            if values or table not in shear_scene.OPTIONAL_TABLES:
                out[table] = values
        return out

    def to_toml(self) -> str:
        return dumps_toml(self.to_dict())

    def write(self, path: str | Path) -> None:
        Path(path).write_text(self.to_toml(), encoding="utf-8")

    def with_values(self, overrides: Mapping[str, Any]) -> "Scene":
        """A copy with values replaced by dotted key: ``{"warp.tensile_modulus_Pa": 2e9}``;
        None unsets an optional key (a required one is then named as missing)."""
        data = self.to_dict()
        for key, value in overrides.items():
            parts = key.split(".")
            if len(parts) == 1:
                if key != "name":
                    raise SceneError(f"unknown key {key!r}{_suggest(key, _all_keys())}")
                data["name"] = value
                continue
            if len(parts) != 2 or parts[0] not in _TABLES:
                raise SceneError(f"unknown key {key!r}{_suggest(key, _all_keys())}")
            table, field = parts
            if field not in _FIELDS[table]:
                raise SceneError(f"unknown key {key!r}{_suggest(key, _all_keys())}")
            if value is None:
                data.setdefault(table, {}).pop(field, None)
            else:
                data.setdefault(table, {})[field] = value
        return scene_from_dict(data)


_TABLES: dict[str, type] = {
    "warp": Yarn,
    "weft": Yarn,
    "weave": Weave,
    "contact": Contact,
    "load": Load,
    "discretization": Discretization,
    "domain": Domain,
    "shear_test": shear_scene.ShearTest,
}
_FIELDS = {t: {f.name: f for f in dataclasses.fields(c)} for t, c in _TABLES.items()}
_OPTIONAL = ({("load", "warp_factors"), ("load", "weft_factors"), ("weave", "pattern")}
             | shear_scene.OPTIONAL_KEYS | {("shear_test", k) for k in _FIELDS["shear_test"]})


def _all_keys() -> list[str]:
    return ["name"] + [f"{t}.{k}" for t, fs in _FIELDS.items() for k in fs]


def key_types() -> dict[str, str]:
    """Every dotted scene key and its value type: "float", "int", "bool", "str" or
    "tuple[float, ...]" (the optional per-yarn load factors)."""
    return {"name": "str", **{f"{t}.{k}": str(f.type).replace(" | None", "")
                              for t, fs in _FIELDS.items() for k, f in fs.items()}}


def _suggest(word: str, options: list[str]) -> str:
    near = difflib.get_close_matches(word, options, n=1, cutoff=0.5)
    return f" (did you mean {near[0]!r}?)" if near else ""


def _coerce(key: str, value: Any, annotation: str) -> Any:
    """Type-check one TOML value against the dataclass field annotation."""
    if key == weaves.FIELD:
        return weaves.scene_value(value)
    if annotation == "float":
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise SceneError(f"{key} must be a number (got {value!r})")
        return float(value)
    if annotation == "int":
        if isinstance(value, bool) or not isinstance(value, int):
            raise SceneError(f"{key} must be an integer (got {value!r})")
        return value
    if annotation == "bool":
        if not isinstance(value, bool):
            raise SceneError(f"{key} must be true or false (got {value!r})")
        return value
    if annotation == "str":
        if not isinstance(value, str):
            raise SceneError(f"{key} must be a string (got {value!r})")
        return value
    if annotation.startswith("tuple"):
        if not isinstance(value, (list, tuple)):
            raise SceneError(f"{key} must be a list of numbers (got {value!r})")
        return tuple(_coerce(f"{key}[{i}]", v, "float") for i, v in enumerate(value))
    raise AssertionError(annotation)  # pragma: no cover - schema is closed


def scene_from_dict(data: Mapping[str, Any]) -> Scene:
    """Make a Scene from the nested mapping of the TOML schema (strict keys)."""
    if not isinstance(data, Mapping):
        raise SceneError("a scene must be a table")
    top = set(data) - {"name"} - set(_TABLES)
    for key in sorted(top):
        raise SceneError(f"unknown key {key!r}{_suggest(key, ['name', *_TABLES])}")
    if "name" not in data:
        raise SceneError("missing key 'name'")
    name = _coerce("name", data["name"], "str")
    parts: dict[str, Any] = {}
    for table, cls in _TABLES.items():
        if table not in data and table in shear_scene.OPTIONAL_TABLES:
            continue
        if table not in data:
            raise SceneError(f"missing table [{table}]")
        section = data[table]
        if not isinstance(section, Mapping):
            raise SceneError(f"{table} must be a table (got {section!r})")
        for key in section:
            if key not in _FIELDS[table]:
                raise SceneError(
                    f"unknown key '{table}.{key}'"
                    f"{_suggest(f'{table}.{key}', [f'{table}.{k}' for k in _FIELDS[table]])}"
                )
        kwargs = {}
        for fname, f in _FIELDS[table].items():
            dotted = f"{table}.{fname}"
            if fname not in section:
                if (table, fname) in _OPTIONAL:
                    continue
                raise SceneError(f"missing key '{dotted}'")
            annotation = str(f.type).replace(" | None", "")
            kwargs[fname] = _coerce(dotted, section[fname], annotation)
        parts[table] = cls(**kwargs)
    return Scene(name=name, **parts)


def loads_scene(text: str, source: str = "<string>") -> Scene:
    """A scene from TOML text (``source`` names it in error messages)."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SceneError(f"{source}: malformed TOML: {exc}") from None
    return scene_from_dict(data)


def load_scene(path: str | Path) -> Scene:
    """Read a scene file (TOML, the schema of this module's docstring)."""
    return loads_scene(read_text(path, "scene file", SceneError, "TOML"), source=str(path))


# --------------------------------------------------------------------------- validation
_POSITIVE = {
    "warp": [f.name for f in dataclasses.fields(Yarn)
             if f.name != "poisson_ratio" and f.name not in shear_scene.YARN_KEYS],
    "weft": [f.name for f in dataclasses.fields(Yarn)
             if f.name != "poisson_ratio" and f.name not in shear_scene.YARN_KEYS],
    "weave": ["warp_spacing_m", "weft_spacing_m"],
}


def _validate(scene: Scene) -> None:
    if not scene.name.strip():
        raise SceneError("name must not be empty")
    try:
        scene.name.encode("utf-8")
    except UnicodeEncodeError:
        raise SceneError("name must be Unicode text that UTF-8 can write (it holds a lone "
                         "surrogate)") from None
    for table in _TABLES:
        obj = getattr(scene, table)
        for f in dataclasses.fields(obj):
            v = getattr(obj, f.name)
            values = v if isinstance(v, tuple) else (v,)
            for x in values:
                if isinstance(x, float) and not math.isfinite(x):
                    raise SceneError(f"{table}.{f.name} must be finite (got {x!r})")
    for table, names in _POSITIVE.items():
        obj = getattr(scene, table)
        for n in names:
            v = getattr(obj, n)
            if not v > 0:
                raise SceneError(f"{table}.{n} must be > 0 (got {v!r})")
    for table in ("warp", "weft"):
        nu = getattr(scene, table).poisson_ratio
        if not 0.0 < nu < 1.0:
            raise SceneError(f"{table}.poisson_ratio must be in (0, 1) (got {nu!r})")
    w = scene.weave
    for n in ("warp_count", "weft_count"):
        if getattr(w, n) < 2:
            raise SceneError(f"weave.{n} must be >= 2 (got {getattr(w, n)!r})")
    weaves.validate(w.pattern, w.warp_count, w.weft_count)
    if w.warp_spacing_m <= scene.warp.diameter_m:
        raise SceneError(
            f"weave.warp_spacing_m = {w.warp_spacing_m!r} cannot be woven: neighbouring warps "
            f"of diameter {scene.warp.diameter_m!r} m would overlap (spacing must exceed the diameter)"
        )
    if w.weft_spacing_m <= scene.weft.diameter_m:
        raise SceneError(
            f"weave.weft_spacing_m = {w.weft_spacing_m!r} cannot be woven: neighbouring wefts "
            f"of diameter {scene.weft.diameter_m!r} m would overlap (spacing must exceed the diameter)"
        )
    if scene.contact.points < 1:
        raise SceneError(f"contact.points must be >= 1 (got {scene.contact.points!r})")
    if scene.load.steps < 1:
        raise SceneError(f"load.steps must be >= 1 (got {scene.load.steps!r})")
    if scene.discretization.segments_per_half_wave < 2:
        raise SceneError(
            "discretization.segments_per_half_wave must be >= 2 "
            f"(got {scene.discretization.segments_per_half_wave!r})"
        )
    for n, count in (("warp_factors", w.warp_count), ("weft_factors", w.weft_count)):
        f = getattr(scene.load, n)
        if f is not None and len(f) != count:
            raise SceneError(f"load.{n} must have {count} entries, one per yarn (got {len(f)})")
    if scene.domain.kind not in DOMAIN_KINDS:
        raise SceneError(
            f"domain.kind must be one of {', '.join(DOMAIN_KINDS)} (got {scene.domain.kind!r})"
            f"{_suggest(scene.domain.kind, list(DOMAIN_KINDS))}"
        )
    shear_scene.validate(scene)
    too_big = limit_problem(scene)
    if too_big:
        raise SceneError(too_big)
