"""Helpers shared by the sub-commands' runs: JSON output (written by ``tracked_ems.sim.report``) and a
scenario from a CSV, a bundled name or a bag. (Options shared by their parsers: ``cli.options``.)"""

from __future__ import annotations

from typing import Any

from tracked_ems.sim.report import write_json
from tracked_ems.sim.scenario import Scenario

__all__ = ["load_scenario_spec", "write_json"]


def load_scenario_spec(spec: str, remap: dict[str, str] | None = None) -> tuple[Scenario, dict[str, Any]]:
    """A scenario and, for a bag, what came from where (``tracked_ems.replay.scenario``; imported only
    for a bag: it brings rclpy's message types)."""
    from tracked_ems.bags.bagdir import is_bag

    if is_bag(spec):
        from tracked_ems.replay.scenario import bag_scenario

        drive = bag_scenario(spec, remap)
        return drive.scenario, drive.info
    from tracked_ems.sim.scenario import load_scenario

    return load_scenario(spec), {}
