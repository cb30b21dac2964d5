"""A strict CSV reader for the tests: every file the project writes must read back.

Every cell of a column that is not declared text must be a plain decimal
number (digits, optional fraction and exponent, or ``nan`` / ``inf``) that
``float()`` accepts; the header has unique names and every row its width.
Where pandas is installed, it must read every such column as a number too.
"""

from __future__ import annotations

import csv
import importlib.util
import math
import re
from pathlib import Path

NUMBER = re.compile(r"[+-]?(\d+(\.\d*)?|\.\d+)([eE][+-]?\d+)?|[+-]?(nan|inf)")
#: Columns that hold words in the files of woven_nlp and its scripts.
TEXT_COLUMNS = frozenset({"status", "flags", "reason", "preset", "label", "failed",
                          "validity"})


def read_strict(path: str | Path, text_columns=TEXT_COLUMNS, allow_nan=(),
                allow_empty=lambda row: False) -> list[dict]:
    """The rows of ``path`` as dicts of floats (text columns as str); AssertionError on any
    cell that is not a plain number, on a duplicate header or a ragged row. ``nan`` is
    accepted only in the columns of ``allow_nan`` (``"*"``: every column); an empty cell
    (a missing value, read as nan) only in a row for which ``allow_empty(cells)`` is true,
    ``cells`` the row's text by column name."""
    path = Path(path)
    with path.open(newline="", encoding="utf-8") as fh:
        table = list(csv.reader(fh, strict=True))
    assert table, f"{path.name}: empty file"
    header, body = table[0], table[1:]
    assert len(set(header)) == len(header), f"{path.name}: duplicate column names"
    rows = []
    for n, cells in enumerate(body, start=2):
        assert len(cells) == len(header), f"{path.name}:{n}: {len(cells)} cells, header {len(header)}"
        row = {}
        empty_ok = allow_empty(dict(zip(header, cells)))
        for name, cell in zip(header, cells):
            if name in text_columns:
                row[name] = cell
                continue
            if cell == "" and empty_ok:
                row[name] = math.nan
                continue
            assert NUMBER.fullmatch(cell), f"{path.name}:{n}: {name} = {cell!r} is not a number"
            value = float(cell)
            if math.isnan(value):
                assert "*" in allow_nan or name in allow_nan, f"{path.name}:{n}: {name} is nan"
            row[name] = value
        rows.append(row)
    if importlib.util.find_spec("pandas") is not None:
        import pandas

        frame = pandas.read_csv(path)
        for name in header:
            if name not in text_columns and len(frame):
                assert pandas.api.types.is_numeric_dtype(frame[name]), \
                    f"{path.name}: pandas reads {name} as {frame[name].dtype}"
    return rows
