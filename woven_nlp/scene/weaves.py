r"""A single-layer weave as its interlacing pattern (docs/model.md §11).

A pattern is a 0/1 matrix P over one repeat, one row per warp k and one
column per weft j, P[k][j] = 1 where warp k lies on top of weft j. Every warp
and every weft must change side at least once in the repeat (else it is not
woven). Named patterns (right-hand, warp-faced where it matters)::

    plain        P = [[1, 0], [0, 1]]                      repeat 2
    twill-n/m    P[k][j] = 1  iff  (j − k) mod (n + m) < n   repeat n + m  (n, m ≥ 1)
    basket-2/2   P[k][j] = plain[k // 2][j // 2]            repeat 4
    satin-5      P[k][j] = 0  iff  j ≡ 2k (mod 5)           repeat 5
    satin-8      P[k][j] = 0  iff  j ≡ 3k (mod 8)           repeat 8

(twill: each warp over n wefts then under m, its start moving by one weft
from one warp to the next; satin-5: under 1, over 4, the interlacing moving
by 2 wefts; satin-8: under 1, over 7, moving by 3.) twill-1/1 is the plain
weave.

The scene's crossings tile the smallest repeat over warp_count × weft_count
yarns, so both counts must be multiples of it. The crossing signs follow the
engine's plain-weave convention (:mod:`woven_nlp.model.patch`, indexed [weft j,
warp k]): sign[j, k] = +1 where warp k is on top, 2·P[k mod R][j mod C] − 1;
for ``plain`` that is +1 exactly where j + k is even.

Two patterns are the same fabric when their smallest repeats are equal up to
a cyclic shift of rows and columns (the same cloth, looked at from another
yarn). Under every load the model is also symmetric under z → −z, so a shift
of the plain weave by one yarn (its mirror image) is the plain weave.
"""

from __future__ import annotations

import difflib
import functools
import re
from typing import Any

import numpy as np

from woven_nlp.scene.errors import SceneError

FIELD = "weave.pattern"
NAMES = ("plain", "twill-n/m", "basket-2/2", "satin-5", "satin-8")
_SATINS = {"satin-5": (5, 2), "satin-8": (8, 3)}  # repeat, move of the interlacing
_TWILL = re.compile(r"twill-(\d+)/(\d+)")
_EXAMPLES = ["plain", "twill-2/1", "twill-2/2", "twill-3/1", "basket-2/2", "satin-5", "satin-8"]


def describe(pattern: Any) -> str:
    """A pattern as it is written in a scene file (a long matrix by its size only)."""
    if isinstance(pattern, str):
        return repr(pattern)
    try:
        rows = [list(r) for r in pattern]
    except TypeError:
        return repr(pattern)
    if len(rows) > 8 or any(len(r) > 8 for r in rows):
        return f"a {len(rows)}-row matrix"
    return "[" + ", ".join("[" + ", ".join(str(v) for v in r) + "]" for r in rows) + "]"


def twill(over: int, under: int) -> np.ndarray:
    """twill-over/under: P[k][j] = 1 iff (j − k) mod (over + under) < over."""
    r = over + under
    warp, weft = np.arange(r)[:, None], np.arange(r)[None, :]
    return ((weft - warp) % r < over).astype(np.int8)


def satin(repeat: int, move: int) -> np.ndarray:
    """Satin: warp k under weft (move·k) mod repeat only."""
    out = np.ones((repeat, repeat), np.int8)
    out[np.arange(repeat), (move * np.arange(repeat)) % repeat] = 0
    return out


def _named(name: str) -> np.ndarray:
    if name == "plain":
        return np.array([[1, 0], [0, 1]], np.int8)
    if name == "basket-2/2":
        return np.kron(_named("plain"), np.ones((2, 2), np.int8))
    if name in _SATINS:
        return satin(*_SATINS[name])
    if name.startswith("twill"):
        m = _TWILL.fullmatch(name)
        if not m or int(m.group(1)) < 1 or int(m.group(2)) < 1:
            raise SceneError(f"{FIELD} = {name!r} is not a twill: write twill-n/m with "
                             "integers n, m >= 1 (e.g. 'twill-2/1')")
        return twill(int(m.group(1)), int(m.group(2)))
    near = difflib.get_close_matches(name, _EXAMPLES, n=1, cutoff=0.5)
    hint = f" (did you mean {near[0]!r}?)" if near else ""
    raise SceneError(f"{FIELD} = {name!r} is not a known weave{hint}; known: "
                     f"{', '.join(NAMES)}, or a matrix of 0/1 (rows = warps, columns = wefts)")


def _explicit(rows: Any) -> np.ndarray:
    if not isinstance(rows, (list, tuple)) or not rows:
        raise SceneError(f"{FIELD} must be a weave name or a non-empty matrix of 0/1 "
                         f"(got {rows!r})")
    width = None
    for k, row in enumerate(rows):
        if not isinstance(row, (list, tuple)) or not row:
            raise SceneError(f"{FIELD}: row {k} (warp {k}) must be a non-empty list of 0/1 "
                             f"(got {row!r})")
        if width is None:
            width = len(row)
        elif len(row) != width:
            raise SceneError(f"{FIELD}: ragged matrix, row {k} (warp {k}) has length "
                             f"{len(row)}, row 0 has length {width}")
        for j, v in enumerate(row):
            if isinstance(v, bool) or not isinstance(v, int) or v not in (0, 1):
                raise SceneError(f"{FIELD}[{k}][{j}] must be 0 or 1 (got {v!r})")
    return np.array(rows, np.int8)


def scene_value(value: Any) -> str | tuple[tuple[Any, ...], ...]:
    """A TOML value of ``weave.pattern`` as the scene holds it: a name, or the matrix as a
    tuple of row tuples (entries checked by :func:`validate`)."""
    if isinstance(value, str):
        return value
    if isinstance(value, (list, tuple)) and all(isinstance(r, (list, tuple)) for r in value):
        return tuple(tuple(r) for r in value)
    raise SceneError(f"{FIELD} must be a weave name or a non-empty matrix of 0/1 "
                     f"(got {value!r})")


def pattern_matrix(pattern: Any) -> np.ndarray:
    """The 0/1 matrix (rows = warps, columns = wefts) of a name or an explicit matrix,
    checked: every warp and every weft changes side over the repeat."""
    p = _named(pattern) if isinstance(pattern, str) else _explicit(pattern)
    for k, row in enumerate(p):
        if row.min() == row.max():
            raise SceneError(f"{FIELD}: warp {k} (row {k}) never changes side over the "
                             f"repeat (always {'over' if row[0] else 'under'}): it is not woven")
    for j, col in enumerate(p.T):
        if col.min() == col.max():
            raise SceneError(f"{FIELD}: weft {j} (column {j}) never changes side over the "
                             f"repeat (always {'under' if col[0] else 'over'}): it is not woven")
    return p


def _period(p: np.ndarray, axis: int) -> int:
    n = p.shape[axis]
    return next(d for d in range(1, n + 1) if n % d == 0 and np.array_equal(
        np.roll(p, d, axis=axis), p))


def smallest_repeat(pattern: Any) -> np.ndarray:
    """The smallest R × C matrix whose tiling is the pattern: R the smallest divisor of
    the row count with P invariant under a shift of R rows, C likewise for columns."""
    value = scene_value(pattern)
    return _smallest_repeat(value, repr(value)).copy()


@functools.lru_cache(maxsize=64)
def _smallest_repeat(pattern, text: str) -> np.ndarray:
    # cached by the scene's own (hashable) value and its text (True == 1 as a key, but a
    # matrix holding True is refused): every scene of a study validates its pattern
    p = pattern_matrix(pattern)
    return p[:_period(p, 0), :_period(p, 1)]


def same_fabric(a: Any, b: Any) -> bool:
    """Whether two patterns are one fabric: equal smallest repeats up to a cyclic shift."""
    pa, pb = smallest_repeat(a), smallest_repeat(b)
    if pa.shape != pb.shape:
        return False
    rows, cols = pa.shape
    return any(np.array_equal(np.roll(pa, (dr, dc), axis=(0, 1)), pb)
               for dr in range(rows) for dc in range(cols))


def _named_repeat(pattern: Any) -> tuple[int, int] | None:
    """Repeat of a well-formed twill name without building it (a huge twill is refused by
    the yarn counts before its matrix is made)."""
    m = _TWILL.fullmatch(pattern) if isinstance(pattern, str) else None
    if m and int(m.group(1)) >= 1 and int(m.group(2)) >= 1:
        r = int(m.group(1)) + int(m.group(2))
        return r, r
    return None


def _check_counts(repeat: tuple[int, int], warp_count: int, weft_count: int, what: str):
    for field, count, size, yarns in (("warp_count", warp_count, repeat[0], "warps"),
                                      ("weft_count", weft_count, repeat[1], "wefts")):
        if count % size:
            raise SceneError(f"weave.{field} = {count} is not a multiple of the repeat of "
                             f"{what} ({size} {yarns}; {FIELD} sets it)")


def validate(pattern: Any, warp_count: int, weft_count: int) -> None:
    """SceneError (naming the field) unless ``pattern`` is a weave whose smallest repeat
    tiles warp_count × weft_count yarns."""
    early = _named_repeat(pattern)
    if early is not None:
        _check_counts(early, warp_count, weft_count, describe(pattern))
    _check_counts(smallest_repeat(pattern).shape, warp_count, weft_count, describe(pattern))


def crossing_signs(pattern: Any, warp_count: int, weft_count: int) -> np.ndarray:
    """(weft_count, warp_count) crossing signs, [j, k] = +1 where warp k is on top of weft j
    (the engine's ``sign``): the smallest repeat tiled, 2·P[k mod R][j mod C] − 1."""
    validate(pattern, warp_count, weft_count)
    p = smallest_repeat(pattern)
    rows, cols = p.shape
    tiled = np.tile(p, (warp_count // rows, weft_count // cols))
    return (2.0 * tiled - 1.0).T


def is_plain(pattern) -> bool:
    """Whether the pattern is the plain weave (up to a shift by whole yarns)."""
    value = scene_value(pattern)
    return _is_plain(value, repr(value))


@functools.lru_cache(maxsize=64)
def _is_plain(pattern, text: str) -> bool:
    return same_fabric(pattern, "plain")


def one_repeat(scene) -> bool:
    """Whether ``scene`` is solved on one repeat of its pattern: a weave other than plain,
    under uniform load, with the domain chosen automatically."""
    return (not is_plain(scene.weave.pattern) and scene.domain.kind == "auto"
            and scene.load.uniform)


def repeat_scene(scene):
    """``scene`` cut to one repeat of its pattern, a periodic patch."""
    rows, cols = smallest_repeat(scene.weave.pattern).shape  # rows = warps, cols = wefts
    return scene.with_values({"weave.warp_count": rows, "weave.weft_count": cols,
                              "domain.kind": "periodic-patch"})


def require_solved(scene) -> None:
    """SceneError (naming the field) unless the scene's pattern is a weave whose repeat
    tiles its yarns: every such weave is solved (woven_nlp.solve.patch.weave_patch)."""
    w = scene.weave
    validate(w.pattern, w.warp_count, w.weft_count)
