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

from ..errors import InputError, excerpt
from .materials import suggest
from .schema import MEANINGS, PLAUSIBLE, SYNONYMS, ZERO_ALLOWED, implausible, si_unit
from .units import unit_factor

_UNIT_LIKE = re.compile(r"^[A-Za-zµ][A-Za-zµ/*^ ._0-9-]*$")  # mm, m/s, mPa s, kg/m^3
_DECIMAL_COMMA = re.compile(r"^[+-]?\d*,\d+$")
_HEADER = re.compile(r"^\s*([A-Za-z_][A-Za-z0-9_]*)\s*(?:\[\s*([^\]]*?)\s*\])?\s*$")


@dataclass
class Problems:
    """Problems found in one file, reported together."""

    path: Path
    items: list = field(default_factory=list)
    rows: set = field(default_factory=set)  # the rows with a problem
    warnings: list = field(default_factory=list)  # said after the problems, if any

    def add(self, row, column, message):
        where = f"{self.path}"
        if row is not None:
            self.rows.add(row)
            where += f", row {row}"
        if column is not None:
            where += f", column {excerpt(column)}"
        self.items.append(f"{where}: {message}")

    def add_rows(self, rows, column, message):
        """One problem shared by many rows (a column in the wrong unit)."""
        self.rows.update(rows)
        span = f"rows {rows[0]} to {rows[-1]}" if len(rows) > 2 else f"rows {rows[0]}, {rows[1]}"
        self.items.append(f"{self.path}, {span}, column {excerpt(column)}: {message}")

    def raise_if_any(self):
        """Raise the problems, if any, in one :class:`InputError`: every problem first,
        then every warning of the rows without one (so that one pass names them all)."""
        if self.items:
            n, w = len(self.items), len(self.warnings)
            head = f"{n} problem{'s' if n > 1 else ''} in {self.path}:\n" if n > 1 or w else ""
            tail = ""
            if w:
                tail = f"\nand {w} warning{'s' if w > 1 else ''} on the other rows:\n" + "\n".join(
                    f"WARNING: {x}" for x in self.warnings
                )
            raise InputError(head + "\n".join(self.items) + tail)


@dataclass
class Table:
    """A parsed CSV: SI values by column name, with the file row of each record."""

    path: Path
    columns: dict  # name -> list of raw cell strings (or None when empty)
    units: dict  # name -> factor to SI
    rows: list  # file row number (1-based) of each record
    ignored: list
    header_row: int = 1
    stated: dict = field(default_factory=dict)  # name -> the unit its header states
    extra: dict = field(default_factory=dict)  # an ignored column's name -> its cells


def _lines(text: str) -> list[str]:
    """The file's lines, as a spreadsheet counts them (LF, CRLF or CR line ends)."""
    return text.replace("\r\n", "\n").replace("\r", "\n").split("\n")


# the states of a CSV record as its characters are read (Python's csv module, strict=False)
_START, _PLAIN, _QUOTED, _CLOSED = range(4)


def _scan(line: str, state: int, field: int) -> tuple[int, int]:
    """(state, field index) after reading ``line`` from ``state`` in field ``field``.

    A quote opens a quoted cell only at the start of a cell; inside one, a doubled quote is
    a quote and commas and line ends are data.
    """
    for ch in line:
        if state == _QUOTED:
            if ch == '"':
                state = _CLOSED
        elif ch == ",":
            state, field = _START, field + 1
        elif ch == '"' and state in (_START, _CLOSED):
            state = _QUOTED
        else:
            state = _PLAIN
    return state, field


@dataclass
class Record:
    """One CSV record: its cells and the file rows it spans (more than one where a quoted
    cell holds a line break)."""

    row: int
    last_row: int
    cells: list


def records(text: str, problems: Problems) -> list[Record]:
    """Every record of a CSV text, read as CSV first: quoted cells are data (they may hold
    commas, line breaks and lines that start with ``#``); comments (``#`` first) and blank
    lines are skipped only outside quotes. A quote that never closes is reported at the row
    that opened it, and nothing after it is read."""
    out: list = []
    lines = _lines(text)
    i = 0
    while i < len(lines):
        line = lines[i]
        if not line.strip() or line.lstrip().startswith("#"):
            i += 1
            continue
        first, state, field, chunk = i, _START, 0, []
        while True:
            chunk.append(lines[i])
            state, field = _scan(lines[i], state, field)
            i += 1
            if state != _QUOTED or i == len(lines):
                break
            state = _QUOTED  # the line end is data inside the quoted cell
        if state == _QUOTED:
            problems.add(
                first + 1,
                None,
                f'a quote (") opens a cell (field {field + 1}) that never closes, so every '
                "later row would be read into it; close the quote or remove it",
            )
            return out
        try:
            cells = next(csv.reader(io.StringIO("\n".join(chunk))), [])
        except csv.Error:  # a cell longer than the csv module reads (131,072 characters)
            problems.add(
                first + 1,
                None,
                f"a cell is longer than {csv.field_size_limit():,} characters; a campaign's "
                "cells hold numbers, names and short notes: shorten it (or keep long notes "
                "in campaign.toml)",
            )
            return out
        out.append(Record(first + 1, i, cells))
    return out


MAX_BYTES = 512 * 2**20  # a campaign file larger than this is refused before it is read


def read_table(path: Path, known: dict, problems: Problems) -> Table | None:
    try:
        size = path.stat().st_size
        if size > MAX_BYTES:
            problems.add(
                None,
                None,
                f"is {size / 2**20:,.0f} MiB; campaign files of up to {MAX_BYTES / 2**20:.0f} "
                "MiB are read (a million impacts take about 60 MiB): split it, or check that "
                "it is the campaign's table",
            )
            return None
        text = path.read_text(encoding="utf-8-sig")
    except UnicodeDecodeError:
        problems.add(None, None, "is not UTF-8 text; save it as CSV (UTF-8)")
        return None
    except OSError as err:
        problems.add(None, None, f"cannot be read ({err.strerror}); check its permissions")
        return None
    parsed = records(text, problems)
    if not parsed:
        if not problems.items:
            problems.add(None, None, "is empty; it needs a header row and one row per record")
        return None
    header_row, header = parsed[0].row, parsed[0].cells
    if _separator(path, header_row, header, problems):
        return None
    while len(header) > 1 and not header[-1].strip():  # a trailing comma on every line
        header = header[:-1]
    names: list = []
    units: dict = {}
    seen: dict = {}
    ignored: list = []
    stated: dict = {}
    extra_at: dict = {}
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
            if m.group(1).strip() not in extra_at.values():  # a repeated one: the first
                extra_at[j] = m.group(1).strip()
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
                    stated[name] = unit.strip()
                except InputError as err:
                    problems.add(header_row, cell, f"{err}; the column holds a {kind}")
        elif kind is not None:
            units[name] = 1.0
        names.append(name)
    data = [r for r in parsed[1:] if any(c.strip() for c in r.cells)]  # not ",,,,"
    if not data:
        problems.add(None, None, "has a header but no data rows")
    elif _units_row(data[0], names, known, problems):
        return None
    columns: dict[str, list] = {n: [] for n in names if n is not None}
    extra: dict[str, list] = {n: [] for n in extra_at.values()}
    rows = []
    for record in data:
        cells = record.cells
        while len(cells) > len(header) and not cells[-1].strip():  # trailing empty cells
            cells = cells[:-1]
        if len(cells) != len(header):
            spans = (
                f" (a quoted cell runs from row {record.row} to row {record.last_row}: check "
                "for an unclosed quote)"
                if record.last_row > record.row
                else ""
            )
            problems.add(
                record.row,
                None,
                f"has {len(cells)} fields but the header has {len(header)}{spans}; check for a "
                "missing or extra comma (a decimal comma, 3,1 for 3.1, splits a number in two)",
            )
            continue
        swallowed = _swallowed_rows(record, len(header))
        if swallowed:
            problems.add(
                record.row,
                None,
                f"a quoted cell runs from row {record.row} to row {record.last_row} and holds "
                f"{swallowed} line(s) that look like rows of the table; check for an unclosed "
                "quote",
            )
            continue
        rows.append(record.row)
        for name, cell in zip(names, cells):
            if name is not None:
                cell = cell.strip()
                columns[name].append(cell if cell else None)
        for j, name in extra_at.items():
            extra[name].append(cells[j].strip())
    return Table(path, columns, units, rows, ignored, header_row, stated, extra)


def _swallowed_rows(record, n_fields) -> int:
    """How many lines inside the record's multi-line cells read as whole rows of the table
    (as when a stray quote opens a cell that a later stray quote closes)."""
    if record.last_row == record.row:
        return 0
    lines = [ln for cell in record.cells if "\n" in cell for ln in cell.split("\n")[1:]]
    return sum(len(next(csv.reader([ln]), [])) >= max(2, n_fields - 1) for ln in lines)


def _separator(path, row, header, problems) -> bool:
    """Whether the header shows a file separated by semicolons or tabs (reported)."""
    if len(header) != 1:
        return False
    for sep, what in ((";", "semicolons"), ("\t", "tabs")):
        if sep in header[0]:
            problems.add(
                row,
                None,
                f"the columns are separated by {what}, not commas; save the file as CSV "
                "(comma-delimited) with a point as the decimal mark (3.1, not 3,1)",
            )
            return True
    return False


_NO_UNIT = ("-", "1", "–", "—", "none")  # how a units row marks a dimensionless column


def _cut(cell: str, limit: int = 40) -> str:
    """A numeric cell as a message shows it: a long one (``1e-000...0``) cut short."""
    return cell if len(cell) <= limit else cell[:limit] + "..."


def _what(known) -> str:
    """What a row of a table with these columns holds."""
    return "a material" if "kind" in known else "an impact" if "D" in known else "a record"


def _units_row(record, names, known, problems) -> bool:
    """Whether the first data row holds units (``mm``, ``[cm]``) instead of a record."""
    unit_like = []
    for name, cell in zip(names, record.cells):
        cell = cell.strip().strip("[]()")
        if name is None or known[name] is None or not cell:
            continue
        if known[name] == "dimensionless" and cell.lower() in _NO_UNIT:
            continue
        if not _UNIT_LIKE.match(cell):  # a number, or text that is no unit: an impact
            return False
        try:
            unit_factor(cell, known[name], "unit")
        except InputError:
            return False
        unit_like.append(f"{name} [{cell}]")
    if not unit_like:
        return False
    problems.add(
        record.row,
        None,
        f"holds units, not {_what(known)}; put each unit in its column's header "
        f"({', '.join(unit_like[:3])}{', ...' if len(unit_like) > 3 else ''}) and delete the row",
    )
    return True


def _unit(unit: str, kind: str) -> float:
    """A header's unit factor; ``MM`` and the like read as lower case where unambiguous."""
    try:
        return unit_factor(unit, kind, "unit")
    except InputError:
        if unit.lower() == unit:
            raise
        return unit_factor(unit.lower(), kind, "unit")


INTERNAL = {  # the names of what the package adds to every impact: a lab's column is none
    "campaign": "each impact's campaign, where several are fitted together",
    "impact": "the impacts' dimension",
    "transition": "the measured transitions' dimension",
    "file_row": "each impact's row in its file",
    "liquid_source": "where each liquid's properties come from",
    "grain_source": "where each bed's properties come from",
    "energy_from": "which of E, U and h each row gives",
}


def resolve_name(name: str, known: dict):
    """(the known column a header names or None to ignore it, a problem or None).

    Exact names first; then a unique case-insensitive match (``d`` is D); a header that
    matches two known names but for case (``DC``: Dc or dc) is refused, saying which is
    which; common spellings (``height``) and near misses are refused with the name to
    use; anything else (``notes``) is ignored and listed.
    """
    if name in known:
        return name, None
    if name.lower() in INTERNAL:
        return None, (
            f"a name crater_infer keeps for its own ({INTERNAL[name.lower()]}); rename the "
            f"column (e.g. '{name}_label')"
        )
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
    unit = PLAUSIBLE.get(name, (None, None, None))[2]
    slips = []  # (row, cell, SI value, why implausible)
    for i, (row, cell) in enumerate(zip(table.rows, table.columns[name])):
        if cell is None:
            continue
        try:
            value = float(cell)
        except ValueError:
            if _DECIMAL_COMMA.match(cell):
                fixed = cell.replace(",", ".")
                problems.add(row, name, f"{excerpt(cell)} has a decimal comma; write {fixed}")
            else:
                problems.add(
                    row, name, f"{excerpt(cell)} is text in a numeric column; write a number"
                )
            continue
        if not math.isfinite(value):
            problems.add(
                row,
                name,
                f"{_cut(cell)} is not a finite number; write a measured value or leave the "
                "cell empty",
            )
            continue
        if value < 0 or (value == 0 and name not in ZERO_ALLOWED):
            problems.add(
                row,
                name,
                f"{_cut(cell)} must be positive; a {name} of zero or less is not physical",
            )
            continue
        si = value * factor
        if name == "phi" and not si < 1:
            problems.add(
                row, name, f"{_cut(cell)} is not a packing fraction; it must lie in (0, 1)"
            )
            continue
        reason = implausible(name, si)
        if reason:
            slips.append((row, cell, si, reason))
            continue
        out[i] = si
    if name in table.stated:  # the header names its unit: the cell, not the header, slipped
        fine = out[np.isfinite(out)] / factor
        others = (
            f" (the column's other values run from {fine.min():.4g} to {fine.max():.4g} "
            f"{table.stated[name]})"
            if fine.size
            else ""
        )
        fix = f"a typo, such as a slipped decimal point?{others}; correct the cell"
    else:
        fix = (
            f"almost surely a unit slip; if the column is in {unit}, "
            f"write its header as '{name} [{unit}]'"
        )
    if len(slips) > MANY_SLIPS:  # a column in the wrong unit: one problem, not one a row
        rows = [r for r, *_ in slips]
        si = [v for _, _, v, _ in slips]
        problems.add_rows(
            rows,
            name,
            f"{len(rows)} values from {min(si):g} to {max(si):g} {si_unit(name)}, "
            f"{slips[0][3]}, {fix}",
        )
    for row, cell, si, reason in slips if len(slips) <= MANY_SLIPS else ():
        problems.add(row, name, f"{_cut(cell)} means {si:g} {si_unit(name)}, {reason}, {fix}")
    return out


MANY_SLIPS = 3  # implausible values in one column said together beyond this many


def read_checked(path: Path, known: dict, problems: Problems) -> Table:
    """:func:`read_table`'s table; where it has none (a file that cannot be read as a
    table), the problems that say why, raised."""
    table = read_table(path, known, problems)
    if table is None:
        problems.raise_if_any()
        raise InputError(f"{path}: cannot be read as a table")  # read_table said why above
    return table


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


def repeated_rows(table: Table) -> list[tuple[int, int]]:
    """(row, the earlier row it repeats) of every record equal to an earlier one, cell for
    cell as written in the columns read."""
    seen: dict = {}
    out: list = []
    for i, row in enumerate(table.rows):
        key = tuple(cells[i] for cells in table.columns.values())
        if key in seen:
            out.append((row, seen[key]))
        else:
            seen[key] = row
    return out


def texts(table: Table, name: str) -> np.ndarray:
    return np.array(
        [c if c is not None else "" for c in table.columns.get(name, [None] * len(table.rows))],
        dtype=object,
    )
