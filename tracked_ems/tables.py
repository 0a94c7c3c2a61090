"""CSV tables: the one reader for scenarios, road cycles, component maps and traces.

A table is a header line and rows of comma-separated fields. Accepted as spreadsheets and
other tools write them: a UTF-8 byte-order mark, CRLF line ends, spaces around fields,
quoted fields (with commas inside), blank lines and ``#`` comment lines (skipped). A column
is parsed only when asked for, so text columns a caller does not use (track widths, a
timestamp, a mode) do no harm. Errors are ``InputError`` naming the file, the column and
the line.
"""

from __future__ import annotations

import csv
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from tracked_ems.errors import InputError

FloatArray = NDArray[np.float64]

# What one table may hold: a bound checked while reading, so a huge file is refused at its
# first excess row instead of filling memory (callers that size work pass a lower ``max_rows``).
MAX_ROWS = 1_000_000
MAX_COLUMNS = 1_000


@dataclass(frozen=True)
class Table(Mapping[str, FloatArray]):
    """Columns of text by header name; ``table[name]`` is that column as finite floats."""

    source: str  # the file, for messages
    header: tuple[str, ...]
    cells: Mapping[str, tuple[str, ...]]
    lines: tuple[int, ...]  # the file line of each row (1-based, comments and header counted)

    @property
    def n_rows(self) -> int:
        return len(self.lines)

    def __getitem__(self, name: str) -> FloatArray:
        return self.column(name)

    def __iter__(self) -> Iterator[str]:
        return iter(self.header)

    def __len__(self) -> int:
        return len(self.header)

    def __contains__(self, name: object) -> bool:
        return name in self.cells

    def text(self, name: str) -> tuple[str, ...]:
        """Column ``name`` as the stripped text of each row."""
        if name not in self.cells:
            raise InputError(f"{self.source}: no column {name} (columns: {','.join(self.header)})")
        return self.cells[name]

    def column(self, name: str) -> FloatArray:
        """Column ``name`` as floats; a field that is not a finite number is an error naming its line."""
        texts = self.text(name)
        values = np.empty(len(texts), dtype=np.float64)
        for i, text in enumerate(texts):
            try:
                values[i] = float(text)
            except ValueError:
                raise InputError(
                    f"{self.source}, line {self.lines[i]}: column {name} is not numeric ({text!r})"
                ) from None
            if not np.isfinite(values[i]):
                raise InputError(f"{self.source}, line {self.lines[i]}: column {name} has NaN/Inf ({text!r})")
        return values

    def numeric(self) -> dict[str, FloatArray]:
        """Every column whose fields are all finite numbers; the others (text) are left out."""
        out: dict[str, FloatArray] = {}
        for name in self.header:
            try:
                out[name] = self.column(name)
            except InputError:
                continue
        return out


def read_table(path: str | Path, max_rows: int = MAX_ROWS) -> Table:
    """Read a CSV table (see the module docstring for what is accepted); more than ``max_rows``
    data rows or ``MAX_COLUMNS`` columns is an error."""
    file = Path(path)
    header: list[str] | None = None
    rows: list[list[str]] = []
    lines: list[int] = []
    try:
        with file.open(newline="", encoding="utf-8-sig") as handle:  # -sig: a spreadsheet's byte-order mark
            reader = csv.reader(handle, skipinitialspace=True)  # also a quoted field after ", "
            for raw in reader:
                row = [field.strip() for field in raw]
                if not any(row) or row[0].startswith("#"):
                    continue
                if header is None:
                    if len(row) > MAX_COLUMNS:
                        raise InputError(f"{file}, line {reader.line_num}: {len(row)} columns, more than "
                                         f"{MAX_COLUMNS}")
                    header = row
                    continue
                if len(row) != len(header):
                    raise InputError(
                        f"{file}, line {reader.line_num}: {len(row)} fields, the header has {len(header)}"
                    )
                if len(rows) >= max_rows:
                    raise InputError(f"{file}, line {reader.line_num}: more than {max_rows} rows")
                rows.append(row)
                lines.append(reader.line_num)
    except FileNotFoundError:
        raise InputError(f"{file}: file not found") from None
    except (UnicodeDecodeError, csv.Error) as exc:
        raise InputError(f"{file}: not a readable CSV ({exc})") from None
    except IsADirectoryError:
        raise InputError(f"{file}: is a directory, not a CSV file") from None
    except OSError as exc:
        raise InputError(f"{file}: cannot read ({exc.strerror})") from None
    if header is None:
        raise InputError(f"{file}: empty file")
    if len(set(header)) != len(header):
        repeated = sorted({name for name in header if header.count(name) > 1})
        raise InputError(f"{file}: repeated column names in the header: {', '.join(map(repr, repeated))}")
    cells = {name: tuple(row[i] for row in rows) for i, name in enumerate(header)}
    return Table(str(file), tuple(header), cells, tuple(lines))
