"""Helpers shared by the sub-commands: JSON output (written by ``tracked_ems.sim.report``)."""

from __future__ import annotations

from tracked_ems.sim.report import write_json

__all__ = ["write_json"]
