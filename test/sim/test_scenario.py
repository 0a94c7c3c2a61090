import numpy as np
import pytest

from tracked_ems.sim.scenario import PathScenario, TraceScenario, load_scenario

SHARED = __import__("pathlib").Path(__file__).resolve().parents[3] / "shared" / "data"


def write(tmp_path, text, name="s.csv"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_path_with_optional_columns(tmp_path):
    path = write(tmp_path, "x_m,y_m,grade_rad,v_max_mps,stop_s,w\n0,0,0.01,5,0,1\n10,0,0.02,4,30,1\n")
    sc = load_scenario(path)
    assert isinstance(sc, PathScenario)
    assert sc.n_points == 2 and sc.rolling_resistance is None
    np.testing.assert_allclose(sc.stop_s, [0, 30])


def test_trace_grade_is_converted_to_radians(tmp_path):
    sc = load_scenario(write(tmp_path, "time_s,speed_m_s,grade\n0,0,0.1\n1,1,0.1\n"))
    assert isinstance(sc, TraceScenario)
    assert sc.grade_rad[0] == pytest.approx(np.arctan(0.1))


def test_spreadsheet_exports_load_the_same(tmp_path):
    """A byte-order mark (Excel's "CSV UTF-8"), CRLF line ends and spaces after commas."""
    plain = load_scenario(write(tmp_path, "time_s,speed_m_s\n0,0\n1,1.5\n2,2\n", "plain.csv"))
    bom = tmp_path / "bom.csv"
    bom.write_bytes(b"\xef\xbb\xbftime_s, speed_m_s\r\n0, 0\r\n1, 1.5\r\n2, 2\r\n")
    other = load_scenario(bom)
    assert isinstance(other, TraceScenario) and isinstance(plain, TraceScenario)
    np.testing.assert_array_equal(other.speed_mps, plain.speed_mps)
    np.testing.assert_array_equal(other.time_s, plain.time_s)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("a,b\n1,2\n", "expected columns"),
        ("x_m,y_m\n0,0\n", "at least 2 points"),
        ("x_m,y_m\n0,0\n0,0\n", "same"),
        ("x_m,y_m\n0,0\nnan,1\n", "NaN"),
        ("x_m,y_m\n0,0\n1,abc\n", "not numeric"),
        ("x_m,y_m\n0,0\n1\n", "fields"),
        ("time_s,speed_m_s\n0,1\n0,2\n", "increase"),
        ("time_s,speed_m_s\n0,1\n1,-2\n", ">= 0"),
        ("x_m,y_m,grade_rad\n0,0,5\n1,0,5\n", "degrees"),
        ("", "empty"),
    ],
)
def test_bad_csv_names_file_and_problem(tmp_path, text, message):
    path = write(tmp_path, text)
    with pytest.raises(ValueError, match=message) as info:
        load_scenario(path)
    assert str(path) in str(info.value)


def test_missing_file(tmp_path):
    with pytest.raises(ValueError, match="not found"):
        load_scenario(tmp_path / "nope.csv")


@pytest.mark.skipif(not SHARED.is_dir(), reason="no shared data")
def test_real_tracks_and_traces_load():
    for path in sorted((SHARED / "paths").glob("*.csv")):
        assert isinstance(load_scenario(path), PathScenario)
    for name in ("fs_us06.csv", "adv_nycc.csv"):
        assert isinstance(load_scenario(SHARED / "cycles" / name), TraceScenario)
