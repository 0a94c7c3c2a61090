"""tracked_ems/tables.py: the one CSV reader (scenarios, cycles, maps, traces)."""

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tracked_ems.tables import read_table

NAMES = st.lists(st.from_regex(r"[a-z][a-z0-9_]{0,8}", fullmatch=True), min_size=1, max_size=4, unique=True)
VALUES = st.floats(allow_nan=False, allow_infinity=False, width=64)


@st.composite
def tables(draw: st.DrawFn) -> tuple[list[str], list[list[float]]]:
    names = draw(NAMES)
    rows = draw(st.lists(st.lists(VALUES, min_size=len(names), max_size=len(names)), max_size=6))
    return names, rows


@settings(max_examples=60, deadline=None)
@given(
    table=tables(),
    bom=st.booleans(),
    crlf=st.booleans(),
    space=st.sampled_from(["", " ", "  "]),
    comments=st.booleans(),
    text_column=st.booleans(),
)
def test_what_spreadsheets_write_reads_back_exactly(
    tmp_path_factory: pytest.TempPathFactory,
    table: tuple[list[str], list[list[float]]],
    bom: bool,
    crlf: bool,
    space: str,
    comments: bool,
    text_column: bool,
) -> None:
    names, rows = table
    header = [*names, "note"] if text_column else names
    body = [[repr(v) for v in row] + (['"a, b"'] if text_column else []) for row in rows]
    lines = [("," + space).join(header)] + [("," + space).join(r) for r in body]
    if comments:
        lines = ["# a comment, with a comma", *lines[:1], "", "  # indented comment", *lines[1:]]
    end = "\r\n" if crlf else "\n"
    data = (end.join(lines) + end).encode()
    path = tmp_path_factory.getbasetemp() / "property.csv"  # one file, rewritten per example
    path.write_bytes((b"\xef\xbb\xbf" if bom else b"") + data)

    read = read_table(path)
    assert read.header == tuple(header)
    assert read.n_rows == len(rows)
    for i, name in enumerate(names):
        np.testing.assert_array_equal(read.column(name), [row[i] for row in rows])
    assert set(read.numeric()) == set(names) if rows else True
    if text_column:
        assert read.text("note") == ("a, b",) * len(rows)
    assert len(set(read.lines)) == len(rows)  # each row knows its own line


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "bad.csv"
    path.write_text(text)
    return path


@pytest.mark.parametrize(
    ("text", "column", "message"),
    [
        ("x_m,y_m\n0,0\n# note\n1,abc\n", "y_m", r"line 4: column y_m is not numeric \('abc'\)"),
        ("x_m,y_m\n0,nan\n", "y_m", r"line 2: column y_m has NaN/Inf"),
        ("x_m,y_m\n0,0\n", "z_m", r"no column z_m \(columns: x_m,y_m\)"),
    ],
)
def test_a_bad_field_is_named_by_file_column_and_line(tmp_path: Path, text: str, column: str, message: str) -> None:
    path = write(tmp_path, text)
    with pytest.raises(ValueError, match=message) as info:
        read_table(path).column(column)
    assert str(path) in str(info.value)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("x_m,y_m\n0,0\n1\n", r"line 3: 1 fields, the header has 2"),
        ("", "empty file"),
        ("# only a comment\n\n", "empty file"),
        ("a,a\n1,2\n", "repeated column"),
    ],
)
def test_a_malformed_file_is_refused(tmp_path: Path, text: str, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        read_table(write(tmp_path, text))


def test_missing_and_undecodable_files(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="not found"):
        read_table(tmp_path / "nope.csv")
    binary = tmp_path / "b.csv"
    binary.write_bytes(b"x_m\n\xff\xfe\n")
    with pytest.raises(ValueError, match="not a readable CSV"):
        read_table(binary)


def test_text_columns_are_left_out_of_numeric(tmp_path: Path) -> None:
    text = "timestamp,cycle_sec,speed_m_s\n2007-05-21 06:35:46,0,0\n2007-05-21 06:35:47,1,0.5\n"
    table = read_table(write(tmp_path, text))
    assert set(table.numeric()) == {"cycle_sec", "speed_m_s"}
    np.testing.assert_array_equal(table["speed_m_s"], [0.0, 0.5])
