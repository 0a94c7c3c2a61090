"""tracked_ems/tables.py: the one CSV reader (scenarios, cycles, maps, traces)."""

import time
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tracked_ems.errors import InputError
from tracked_ems.tables import MAX_COLUMNS, read_table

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


# --- fuzz (issue 15): any bytes give a Table or one InputError line, never another exception ---------

FIELDS = st.one_of(
    st.sampled_from(["0", "1", "-1", "1e308", "-1e308", "1e309", "1e-320", "nan", "NaN", "inf", "-inf", "Infinity",
                     "", " ", "abc", "1_000", "0x10", "1,5", '"1"', '"a,b"', '"', "#", "\x00", "é", "9" * 400]),
    st.floats(width=64).map(repr),
    st.text(max_size=8),
)
HEADERS = st.lists(st.sampled_from(["x_m", "y_m", "time_s", "speed_m_s", "speed_mps", "grade", "grade_rad",
                                    "stop_s", "v_max_mps", "rolling_resistance", "a", "", "#x", "x_m"]),
                   min_size=0, max_size=6)
ENDS = st.sampled_from(["\n", "\r\n", "\r", "\n\r"])


@st.composite
def hostile_csv(draw: st.DrawFn) -> bytes:
    header = draw(HEADERS)
    rows = draw(st.lists(st.lists(FIELDS, min_size=0, max_size=len(header) + 1), max_size=8))
    lines = [",".join(header)] + [",".join(row) for row in rows]
    if draw(st.booleans()):
        lines.insert(draw(st.integers(0, len(lines))), "# a comment")
    text = "".join(line + draw(ENDS) for line in lines)
    data = text.encode("utf-8", errors="surrogatepass")
    if draw(st.booleans()):
        data = b"\xef\xbb\xbf" + data
    return data


def check_one_line(error: InputError, path: Path) -> None:
    message = str(error)
    assert message and "\n" not in message and "\r" not in message
    assert str(path) in message


@settings(max_examples=300, deadline=None)
@given(data=st.one_of(st.binary(max_size=300), hostile_csv()))
def test_hostile_bytes_give_a_table_or_one_input_error(tmp_path_factory: pytest.TempPathFactory,
                                                       data: bytes) -> None:
    path = tmp_path_factory.getbasetemp() / "hostile.csv"
    path.write_bytes(data)
    started = time.perf_counter()
    try:
        table = read_table(path)
    except InputError as error:
        check_one_line(error, path)
    else:
        assert len(set(table.header)) == len(table.header) and table.n_rows == len(table.lines)
        for name in table.header:  # every column: finite floats or one InputError
            try:
                values = table.column(name)
            except InputError as error:
                check_one_line(error, path)
            else:
                assert values.shape == (table.n_rows,) and np.all(np.isfinite(values))
    assert time.perf_counter() - started < 5.0


def test_only_comments_blank_lines_and_mixed_ends(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="empty file"):
        read_table(write(tmp_path, "# a\r\n\r\n#b\n\r"))
    path = tmp_path / "mixed.csv"
    path.write_bytes(b"a,b\r\n1,2\n3,4\r5,6\r\n")
    np.testing.assert_array_equal(read_table(path)["b"], [2.0, 4.0, 6.0])


def test_row_and_column_bounds(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="line 4: more than 2 rows"):
        read_table(write(tmp_path, "a\n1\n2\n3\n"), max_rows=2)
    with pytest.raises(InputError, match=f"more than {MAX_COLUMNS}"):
        read_table(write(tmp_path, ",".join(f"c{i}" for i in range(MAX_COLUMNS + 1)) + "\n"))
    with pytest.raises(InputError, match="is a directory"):
        read_table(tmp_path)
