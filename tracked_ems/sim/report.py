"""Traces and summaries of a run as files: the CSV trace of the command-line contract.

``write_trace_csv`` writes a finished run at once (atomically: a reader never sees half a file);
``TraceAppender`` writes a running one row by row, each row flushed, so a process killed at any
moment leaves a valid prefix of the trace (the node graph's plant simulator).
"""

from __future__ import annotations

import csv
import os
from collections.abc import Callable
from pathlib import Path
from typing import IO

from tracked_ems.ems.strategy import Mode
from tracked_ems.sim.closed_loop import RunResult
from tracked_ems.sim.plant import StepRecord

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


def trace_row(record: StepRecord, mode: Mode) -> list[str]:
    """One trace row: the step's values (9 significant digits) and the EMS mode."""
    return [f"{getattr(record, c):.9g}" for c in TRACE_COLUMNS] + [mode.name.lower()]


def replace_atomically(path: Path, write: Callable[[IO[str]], None]) -> None:
    """Write ``path`` through a temporary file beside it and rename it into place: a reader (or a
    crash) sees the old file or the new one, never a part."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    try:
        with tmp.open("w", newline="") as handle:
            write(handle)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def write_trace_csv(result: RunResult, path: str | Path) -> None:
    """One row per step [t, t+dt): values over the step, ``soc`` at its start, plus the EMS mode."""

    def write(handle: IO[str]) -> None:
        writer = csv.writer(handle, lineterminator="\n")
        writer.writerow((*TRACE_COLUMNS, "mode"))
        for record, mode in zip(result.records, result.modes):
            writer.writerow(trace_row(record, mode))

    replace_atomically(Path(path), write)


class TraceAppender:
    """The trace of a running run, one flushed row per step (same format as ``write_trace_csv``): the
    file is at every moment the header plus whole rows of the steps so far."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._handle: IO[str] | None = self.path.open("w", newline="")
        self._writer = csv.writer(self._handle, lineterminator="\n")
        self._writer.writerow((*TRACE_COLUMNS, "mode"))
        self._handle.flush()

    def append(self, record: StepRecord, mode: Mode) -> None:
        if self._handle is not None:
            self._writer.writerow(trace_row(record, mode))  # one write() of a whole line, then to the OS
            self._handle.flush()

    def close(self) -> None:
        if self._handle is not None:
            self._handle.close()
            self._handle = None
