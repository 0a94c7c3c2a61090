"""Run files (tracked_ems/sim/report.py): the trace appended row by row is, at every step, a prefix
of the trace written at once, and an atomic replace leaves no temporary file behind."""

from __future__ import annotations

from pathlib import Path

from tracked_ems.model.powertrain import load_powertrain
from tracked_ems.sim.lockstep import LockstepVehicle
from tracked_ems.sim.report import TraceAppender, write_trace_csv
from tracked_ems.sim.scenario import load_scenario


def test_appended_trace_is_a_prefix_of_the_whole_one_at_every_step(tmp_path: Path) -> None:
    vehicle = LockstepVehicle(load_scenario("stop_and_go"), load_powertrain(), 1.0, 10, 0, 1, False)
    appender = TraceAppender(tmp_path / "trace.csv")
    seen = [(tmp_path / "trace.csv").read_text()]
    for _ in range(12):
        vehicle.step(None, None)
        appender.append(vehicle.records[-1], vehicle.modes[-1])
        seen.append((tmp_path / "trace.csv").read_text())  # flushed: what a SIGKILL now would leave
    appender.close()
    write_trace_csv(vehicle.result("test", 0.0, 0.0), tmp_path / "whole.csv")
    whole = (tmp_path / "whole.csv").read_text()
    assert seen[-1] == whole
    for k, text in enumerate(seen):
        assert whole.startswith(text) and len(text.splitlines()) == k + 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["trace.csv", "whole.csv"]
