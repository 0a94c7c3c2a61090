"""Helpers shared by the sub-commands' runs: JSON output (written by ``tracked_ems.sim.report``).
(Options shared by their parsers: ``cli.options``; a scenario from a CSV or a bag: ``replay.inputs``.)"""

from __future__ import annotations

from tracked_ems.sim.report import write_json

__all__ = ["write_json"]
