"""Reading a CSV table of a campaign: headers with units, cells to SI, problems collected.

Every problem of a file is collected and reported at once, each naming the file, the row
(as a spreadsheet counts it: the header is row 1), the column, what is wrong and how to
fix it.
"""

import csv
import io
import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import InputError
from .materials import suggest
from .schema import MEANINGS, PLAUSIBLE, SYNONYMS, ZERO_ALLOWED
from .units import SI_UNITS, unit_factor

_HEADER = re.compile(r"^\s*([A-Za-z_][A-Za-z0-9_]*)\s*(?:\[\s*([^\]]*?)\s*\])?\s*$")


@dataclass
class Problems:
    """Problems found in one file, reported together."""

    path: Path
    items: list = field(default_factory=list)

    def add(self, row, column, message):
        where = f"{self.path}"
        if row is not None:
            where += f", row {row}"
        if column is not None:
            where += f", column {column!r}"
        self.items.append(f"{where}: {message}")

    def raise_if_any(self):
        if self.items:
            n = len(self.items)
            head = f"{n} problem{'s' if n > 1 else ''} in {self.path}:\n" if n > 1 else ""
            raise InputError(head + "\n".join(self.items))


@dataclass
class Table:
    """A parsed CSV: SI values by column name, with the file row of each record."""

    path: Path
    columns: dict  # name -> list of raw cell strings (or None when empty)
    units: dict  # name -> factor to SI
    rows: list  # file row number (1-based) of each record
    ignored: list
    header_row: int = 1


def read_table(path: Path, known: dict, problems: Problems) -> Table | None:
    try:
        text = path.read_text(encoding="utf-8-sig")
    except UnicodeDecodeError:
        problems.add(None, None, "is not UTF-8 text; save it as CSV (UTF-8)")
        return None
    except OSError as err:
        problems.add(None, None, f"cannot be read ({err.strerror}); check its permissions")
        return None
    lines = [(i + 1, line) for i, line in enumerate(text.splitlines())]
    lines = [(i, s) for i, s in lines if s.strip() and not s.lstrip().startswith("#")]
    if not lines:
        problems.add(None, None, "is empty; it needs a header row and one row per record")
        return None
    parsed = list(csv.reader(io.StringIO("\n".join(s for _, s in lines))))
    header_row, header = lines[0][0], parsed[0]
    names, units, seen, ignored = [], {}, {}, []
    for j, cell in enumerate(header):
        m = _HEADER.match(cell)
        if not m:
            problems.add(
                header_row,
                cell,
                "cannot read this header; write it as name or name [unit], e.g. D [mm]",
            )
            names.append(None)
            continue
        name, unit = m.group(1), m.group(2)
        name, problem = resolve_name(name, known)
        if problem:
            problems.add(header_row, cell, problem)
            names.append(None)
            continue
        if name is None:
            ignored.append(m.group(1))
            names.append(None)
            continue
        if name in seen:
            problems.add(
                header_row,
                cell,
                f"duplicated header (also column {seen[name] + 1}); keep one column per quantity",
            )
            names.append(None)
            continue
        seen[name] = j
        kind = known[name]
        if unit:
            if kind is None:
                problems.add(header_row, cell, "a text column takes no unit; remove the brackets")
            else:
                try:
                    units[name] = _unit(unit, kind)
                except InputError as err:
                    problems.add(header_row, cell, f"{err}; the column holds a {kind}")
        elif kind is not None:
            units[name] = 1.0
        names.append(name)
    if len(parsed) == 1:
        problems.add(None, None, "has a header but no data rows")
    columns = {n: [] for n in names if n is not None}
    rows = []
    for (row, _), cells in zip(lines[1:], parsed[1:]):
        if not any(c.strip() for c in cells):  # a spreadsheet's empty row (",,,,")
            continue
        if len(cells) != len(header):
            problems.add(
                row,
                None,
                f"has {len(cells)} fields but the header has {len(header)}; "
                "check for a missing or extra comma",
            )
            continue
        rows.append(row)
        for name, cell in zip(names, cells):
            if name is not None:
                cell = cell.strip()
                columns[name].append(cell if cell else None)
    if len(parsed) > 1 and not any(any(c.strip() for c in cells) for cells in parsed[1:]):
        problems.add(None, None, "has a header but no data rows")
    return Table(path, columns, units, rows, ignored, header_row)


def _unit(unit: str, kind: str) -> float:
    """A header's unit factor; ``MM`` and the like read as lower case where unambiguous."""
    try:
        return unit_factor(unit, kind, "unit")
    except InputError:
        if unit.lower() == unit:
            raise
        return unit_factor(unit.lower(), kind, "unit")


def resolve_name(name: str, known: dict):
    """(the known column a header names or None to ignore it, a problem or None).

    Exact names first; then a unique case-insensitive match (``d`` is D); a header that
    matches two known names but for case (``DC``: Dc or dc) is refused, saying which is
    which; common spellings (``height``) and near misses are refused with the name to
    use; anything else (``notes``) is ignored and listed.
    """
    if name in known:
        return name, None
    folded = [k for k in known if k.lower() == name.lower()]
    if len(folded) == 1:
        return folded[0], None
    if folded:
        which = "; ".join(f"{k} is {MEANINGS.get(k, k)}" for k in folded)
        return None, f"ambiguous column: {which}; write the header as one of them exactly"
    key = name.lower()
    if SYNONYMS.get(key) in known:
        target = SYNONYMS[key]
        return None, (
            f"unknown column; did you mean {target} ({MEANINGS.get(target, target)})? "
            f"write the header as '{target} [unit]'"
        )
    close = suggest(name, known)
    if close:
        return None, f"unknown column{close}"
    return None, None


def numbers(table: Table, name: str, kind: str, problems: Problems) -> np.ndarray:
    """Column ``name`` (a ``kind`` of quantity) in SI, NaN where empty; each bad cell reported."""
    out = np.full(len(table.rows), np.nan)
    factor = table.units.get(name, 1.0)
    lo, hi, unit = PLAUSIBLE.get(name, (None, None, None))
    for i, (row, cell) in enumerate(zip(table.rows, table.columns[name])):
        if cell is None:
            continue
        try:
            value = float(cell)
        except ValueError:
            problems.add(row, name, f"{cell!r} is text in a numeric column; write a number")
            continue
        if not math.isfinite(value):
            problems.add(
                row,
                name,
                f"{cell} is not a finite number; write a measured value or leave the cell empty",
            )
            continue
        if value < 0 or (value == 0 and name not in ZERO_ALLOWED):
            problems.add(
                row, name, f"{cell} must be positive; a {name} of zero or less is not physical"
            )
            continue
        si = value * factor
        if name == "phi" and not si < 1:
            problems.add(row, name, f"{cell} is not a packing fraction; it must lie in (0, 1)")
            continue
        if lo is not None and si > 0 and not (lo <= si <= hi):
            problems.add(
                row,
                name,
                f"{cell} means {si:g} {SI_UNITS[kind]}, implausible for {name} (almost surely "
                f"a unit slip); if the column is in {unit}, write its header as '{name} [{unit}]'",
            )
            continue
        out[i] = si
    return out


def require(table: Table, problems: Problems, names, hint: str) -> None:
    """Report each of ``names`` missing from the header (``hint`` may use {name})."""
    for name in names:
        if name not in table.columns:
            problems.add(table.header_row, name, "missing column; " + hint.format(name=name))


def numeric(table: Table, kinds: dict, problems: Problems) -> dict:
    """Every numeric column of the table in SI (NaN where empty), bad cells reported."""
    return {
        n: numbers(table, n, k, problems)
        for n, k in kinds.items()
        if k is not None and n in table.columns
    }


def texts(table: Table, name: str) -> np.ndarray:
    return np.array(
        [c if c is not None else "" for c in table.columns.get(name, [None] * len(table.rows))],
        dtype=object,
    )
