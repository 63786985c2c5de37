"""Designs as CSV: one design a row, the form ``tnmjx sample`` writes and ``tnmjx evaluate`` reads.

Columns (a header row is required; order free):

- ``combination``: the 1-based combination index (1..180);
- the 17 continuous variables by name (:data:`tnmjx.design.variables.NAMES`), SI units;
- optional ``bounds_exempt``: names of variables allowed outside the bounds,
  separated by ``;`` (empty for every design an optimizer or sampler makes).

Floats are written with ``repr`` (exact round trip).  Reading validates the
whole file before returning anything: the first malformed row raises a
:class:`RowError` naming the row and the field.
"""

from __future__ import annotations

import csv
from collections.abc import Sequence
from pathlib import Path

from tnmjx.design import Design, catalogue, variables
from tnmjx.errors import DesignError
from tnmjx.fileio import write_csv_atomic

COMBINATION = "combination"
EXEMPT = "bounds_exempt"
COLUMNS: tuple[str, ...] = (COMBINATION, *variables.NAMES)


class RowError(DesignError):
    """A malformed row of a designs CSV.

    Attributes:
        row: 1-based data row (the header is row 0; the file line is ``row + 1``
            when the file has no blank lines).
        field: the offending column, ``"columns"`` for a wrong value count.
        allowed: the allowed range or form.
    """

    def __init__(self, row: int, field: str, message: str, allowed: str | None = None, path: str = ""):
        super().__init__(field, message, allowed)
        self.row = row
        self.path = path
        where = f"{path}: " if path else ""
        text = f"{where}row {row}, {field}: {message}"
        if allowed is not None:
            text += f" (allowed: {allowed})"
        self.args = (text,)

    def __str__(self) -> str:
        return self.args[0]


def _parse_float(row: int, name: str, text: str, path: str) -> float:
    allowed = variables.CONTINUOUS[variables.INDEX[name]].allowed
    s = text.strip()
    if not s:
        raise RowError(row, name, "empty value", allowed, path)
    try:
        return float(s)
    except ValueError:
        raise RowError(row, name, f"not a number: {text!r}", allowed, path) from None


def _parse_combination(row: int, text: str, path: str) -> int:
    allowed = f"integers 1..{catalogue.N_COMBINATIONS}"
    s = text.strip()
    try:
        value = int(s)
    except ValueError:
        raise RowError(row, COMBINATION, f"not an integer: {text!r}", allowed, path) from None
    if not 1 <= value <= catalogue.N_COMBINATIONS:
        raise RowError(row, COMBINATION, f"unknown combination {value}", allowed, path)
    return value


def parse_rows(header: Sequence[str], rows: Sequence[tuple[int, Sequence[str]]], path: str = "") -> list[Design]:
    """Designs from a header and numbered rows of strings; raises :class:`RowError` on the first bad row."""
    header = [h.strip() for h in header]
    allowed_cols = ", ".join((*COLUMNS, EXEMPT))
    seen = set()
    for h in header:
        if h in seen:
            raise RowError(0, h, "column given twice", allowed_cols, path)
        if h not in COLUMNS and h != EXEMPT:
            raise RowError(0, h or "(empty)", "unknown column", allowed_cols, path)
        seen.add(h)
    for name in COLUMNS:
        if name not in seen:
            raise RowError(0, name, "missing column", allowed_cols, path)
    pos = {h: i for i, h in enumerate(header)}
    designs = []
    for r, values in rows:
        if len(values) != len(header):
            raise RowError(r, "columns", f"{len(values)} values in a file of {len(header)} columns",
                           f"{len(header)} comma-separated values", path)
        combination = _parse_combination(r, values[pos[COMBINATION]], path)
        x = tuple(_parse_float(r, n, values[pos[n]], path) for n in variables.NAMES)
        exempt = frozenset()
        if EXEMPT in pos and values[pos[EXEMPT]].strip():
            exempt = frozenset(s.strip() for s in values[pos[EXEMPT]].split(";") if s.strip())
        try:
            designs.append(Design(x, combination, exempt))
        except DesignError as exc:
            message = str(exc).split(": ", 1)[-1]
            if exc.allowed is not None:
                message = message.removesuffix(f" (allowed: {exc.allowed})")
            raise RowError(r, exc.field, message, exc.allowed, path) from None
    return designs


def read_designs(path: str | Path) -> list[Design]:
    """All designs of a CSV file (see the module doc).

    Raises:
        DesignError: field ``designs`` when the file cannot be read or is empty.
        RowError: for the first malformed row (row and field named).
    """
    path = str(path)
    try:
        with open(path, newline="") as fh:
            lines = list(csv.reader(fh))
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise DesignError("designs", f"cannot read {path!r}: {exc}", "a readable CSV file") from None
    numbered = [(i, row) for i, row in enumerate(lines) if any(cell.strip() for cell in row)]
    if not numbered:
        raise DesignError("designs", f"{path!r} is empty", "a header row and at least one design")
    (_, header), body = numbered[0], numbered[1:]
    if not body:
        raise DesignError("designs", f"{path!r} has a header but no designs", "at least one design row")
    rows = [(k + 1, row) for k, (_, row) in enumerate(body)]
    return parse_rows(header, rows, path)


def write_designs(path: str | Path, designs: Sequence[Design]) -> None:
    """Write ``designs`` as CSV (``bounds_exempt`` only when some design has exemptions)."""
    designs = list(designs)
    exempt = any(d.bounds_exempt for d in designs)
    rows = [[*COLUMNS, EXEMPT] if exempt else list(COLUMNS)]
    for d in designs:
        row = [str(d.combination), *(repr(v) for v in d.x)]
        if exempt:
            row.append(";".join(sorted(d.bounds_exempt)))
        rows.append(row)
    write_csv_atomic(path, rows)
