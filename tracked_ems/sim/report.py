"""Traces and summaries of a run as files: the CSV trace of the command-line contract."""

from __future__ import annotations

import csv
from pathlib import Path

from tracked_ems.sim.closed_loop import RunResult

TRACE_COLUMNS = (
    "t_s",
    "dt_s",
    "v_mps",
    "a_mps2",
    "yaw_rate_radps",
    "grade_rad",
    "p_req_w",
    "p_batt_w",
    "p_gen_w",
    "p_brake_w",
    "engine_speed_rpm",
    "engine_torque_nm",
    "generator_torque_nm",
    "fuel_rate_gps",
    "soc",
)


def write_trace_csv(result: RunResult, path: str | Path) -> None:
    """One row per step [t, t+dt): values over the step, ``soc`` at its start, plus the EMS mode."""
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    with out.open("w", newline="") as handle:
        writer = csv.writer(handle, lineterminator="\n")
        writer.writerow((*TRACE_COLUMNS, "mode"))
        for record, mode in zip(result.records, result.modes):
            writer.writerow([f"{getattr(record, c):.9g}" for c in TRACE_COLUMNS] + [mode.name.lower()])
