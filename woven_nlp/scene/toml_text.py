"""TOML text of the project's flat two-level schema (scenes, fitted scenes, study files).

Written here rather than by a library: the schema is top-level scalars and one level
of tables of scalars and arrays, and the reader is Python's own ``tomllib``; every
string is a TOML basic string with its control characters escaped, every float its
``repr`` (the exact round trip).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, str):
        return '"' + "".join(_toml_char(c) for c in v) + '"'
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {v!r} as TOML")


_TOML_ESCAPES = {"\\": "\\\\", '"': '\\"', "\b": "\\b", "\t": "\\t", "\n": "\\n",
                 "\f": "\\f", "\r": "\\r"}


def _toml_char(c: str) -> str:
    """One character of a TOML basic string: backslash, quote and control characters
    escaped (TOML 1.0 §String), everything else as UTF-8."""
    if c in _TOML_ESCAPES:
        return _TOML_ESCAPES[c]
    if ord(c) < 0x20 or ord(c) == 0x7F:
        return f"\\u{ord(c):04X}"
    return c


def _toml_comment(line: str) -> str:
    """A comment line's text with its control characters (TOML forbids them there, tab
    apart) written as \\uXXXX."""
    return "".join(c if c == "\t" or not (ord(c) < 0x20 or ord(c) == 0x7F)
                   else f"\\u{ord(c):04X}" for c in line)


def dumps_toml(data: Mapping[str, Any], header: str = "") -> str:
    """Write the flat two-level schema (top-level scalars, then one level of tables)."""
    lines = [f"# {_toml_comment(line)}" for line in header.splitlines()]
    for k, v in data.items():
        if not isinstance(v, Mapping):
            lines.append(f"{k} = {_toml_value(v)}")
    for k, v in data.items():
        if isinstance(v, Mapping):
            lines.append("")
            lines.append(f"[{k}]")
            lines.extend(f"{kk} = {_toml_value(vv)}" for kk, vv in v.items())
    return "\n".join(lines) + "\n"
