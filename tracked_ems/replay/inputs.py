"""A scenario named on the command line: a CSV, a bundled name or a bag (its recorded drive).

The bag path imports :mod:`tracked_ems.replay.scenario` (rclpy's message types) only for a bag, so
a CSV scenario starts as fast as before."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from tracked_ems.bags.bagdir import is_bag
from tracked_ems.sim.scenario import Scenario, load_scenario


def load_scenario_spec(spec: str, remap: Mapping[str, str] | None = None) -> tuple[Scenario, dict[str, Any]]:
    """The scenario and, for a bag, what came from where (JSON ``derived_from_bag``)."""
    if is_bag(spec):
        from tracked_ems.replay.scenario import bag_scenario

        drive = bag_scenario(spec, remap)
        return drive.scenario, drive.info
    return load_scenario(spec), {}
