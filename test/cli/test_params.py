"""``tracked-ems params --markdown``: the README carries the current table."""

from __future__ import annotations

from pathlib import Path

from tracked_ems.cli import main
from tracked_ems.cli.params import README_BEGIN, README_END, markdown

README = Path(__file__).resolve().parents[2] / "README.md"


def test_readme_parameter_table_is_current() -> None:
    text = README.read_text()
    assert README_BEGIN in text and README_END in text
    current = text.split(README_BEGIN, 1)[1].split(README_END, 1)[0].strip("\n")
    assert current == markdown().strip("\n"), "README is stale: paste `tracked-ems params --markdown` in"


def test_table_lists_every_section_with_units_and_ranges(capsys) -> None:  # type: ignore[no-untyped-def]
    assert main(["params", "--markdown"]) == 0
    out = capsys.readouterr().out
    assert "| `mpc.report_plan` | `true` |" in out
    assert "| `v_max_mps` | `8.0` | m/s | (0, 50] |" in out
    assert "| `node.input_wait_s` | `0.3` | s | [0, 600] |" in out
    assert out.count("`config/") == 8
