"""Replayed setpoints against recorded ones: matched by stamp, per field the largest
difference and the first differing steps, and a readable verdict."""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any

from tracked_ems.bags.reader import RawMessage
from tracked_ems.errors import InputError
from tracked_ems.ros.convert import SetpointSample, setpoint_from_msg, stamp_to_s
from tracked_ems.ros.topics import GRAPH_TOPICS, TOPIC_SETPOINT, message_class

SETPOINT_FIELDS = ("engine_speed_rpm", "generator_torque_nm", "genset_power_w")


@dataclass(frozen=True)
class Tolerance:
    """How close a replayed setpoint must be to the recorded one (absolute)."""

    engine_speed_rpm: float = 1e-6
    generator_torque_nm: float = 1e-6
    genset_power_w: float = 1e-3

    def __post_init__(self) -> None:
        for name in SETPOINT_FIELDS:
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise InputError(f"tolerance {name} must be finite and >= 0, got {value!r}")


def first_per_stamp(
    setpoint_msgs: Iterable[Any], decision_msgs: Iterable[Any]
) -> tuple[list[SetpointSample], list[Any]]:
    """Setpoints (and their decisions) once per stamp, in stamp order: the EMS resends a
    period's setpoint when its inputs are sent again; the first one is the decision."""
    setpoints: dict[float, SetpointSample] = {}
    for msg in setpoint_msgs:
        setpoints.setdefault(round(stamp_to_s(msg.header.stamp), 9), setpoint_from_msg(msg))
    decisions: dict[float, Any] = {}
    for msg in decision_msgs:
        decisions.setdefault(round(stamp_to_s(msg.header.stamp), 9), msg)
    ordered = sorted(setpoints)
    return [setpoints[t] for t in ordered], [decisions[t] for t in ordered if t in decisions]


def recorded_setpoints(messages: Iterable[RawMessage]) -> list[SetpointSample]:
    """The bag's /ems/genset_setpoint, once per stamp (first kept)."""
    from rclpy.serialization import deserialize_message

    cls = message_class(GRAPH_TOPICS[TOPIC_SETPOINT])
    return first_per_stamp((deserialize_message(m.data, cls) for m in messages), ())[0]


def setpoint_values(s: SetpointSample) -> dict[str, float]:
    """The compared numbers of a setpoint, by SETPOINT_FIELDS name."""
    return {"engine_speed_rpm": s.setpoint.engine_speed_rpm, "generator_torque_nm": s.setpoint.generator_torque_nm,
            "genset_power_w": s.genset_power_w}  # fmt: skip


def mode_name(s: SetpointSample) -> str:
    """The setpoint's mode as the replay JSON writes it (``mpc``, ``fallback_rule``, ...)."""
    return s.mode.name.lower()


def compare_setpoints(
    recorded: Sequence[SetpointSample], replayed: Sequence[SetpointSample], tol: Tolerance
) -> dict[str, Any]:
    """Match by stamp; per field the largest difference, and the first differences, readable."""
    rec = {round(s.t_s, 6): s for s in recorded}
    rep = {round(s.t_s, 6): s for s in replayed}
    common = sorted(rec.keys() & rep.keys())
    max_diff = {name: 0.0 for name in SETPOINT_FIELDS}
    differences: list[dict[str, Any]] = []
    mode_mismatches = 0
    for t in common:
        a, b = setpoint_values(rec[t]), setpoint_values(rep[t])
        row: dict[str, Any] = {}
        for name in SETPOINT_FIELDS:
            diff = abs(a[name] - b[name])
            max_diff[name] = max(max_diff[name], diff)
            if diff > getattr(tol, name):
                row[name] = {"recorded": a[name], "replayed": b[name]}
        if rec[t].mode != rep[t].mode:
            mode_mismatches += 1
            row["mode"] = {"recorded": mode_name(rec[t]), "replayed": mode_name(rep[t])}
        if row:
            differences.append({"t_s": t, **row})
    only_recorded = sorted(rec.keys() - rep.keys())
    only_replayed = sorted(rep.keys() - rec.keys())
    return {
        "recorded": len(rec),
        "replayed": len(rep),
        "matched": len(common),
        "only_recorded_t_s": only_recorded,
        "only_replayed_t_s": only_replayed,
        "max_abs_diff": max_diff,
        "mode_mismatches": mode_mismatches,
        "differing_steps": len(differences),
        "tolerance": {name: getattr(tol, name) for name in SETPOINT_FIELDS},
        "equal_within_tolerance": not differences and not only_recorded and not only_replayed,
        "first_differences": differences[:10],
    }


def describe_comparison(comparison: dict[str, Any], max_rows: int = 5) -> list[str]:
    """Readable lines: the verdict, then the first differing steps."""
    c = comparison
    verdict = "equal" if c["equal_within_tolerance"] else "DIFFERENT"
    diffs = ", ".join(f"{k} {v:.3g}" for k, v in c["max_abs_diff"].items())
    lines = [f"setpoints {verdict}: {c['matched']} matched of {c['recorded']} recorded / {c['replayed']} replayed, "
             f"{c['differing_steps']} differ (max |diff|: {diffs}), {c['mode_mismatches']} mode changes"]  # fmt: skip
    if c["only_recorded_t_s"]:
        lines.append(f"  only in the bag: t = {_times(c['only_recorded_t_s'])}")
    if c["only_replayed_t_s"]:
        lines.append(f"  only in the replay: t = {_times(c['only_replayed_t_s'])}")
    for row in c["first_differences"][:max_rows]:
        parts = [f"{k} {v['recorded']!r} -> {v['replayed']!r}" if k == "mode" else
                 f"{k} {v['recorded']:.6g} -> {v['replayed']:.6g}" for k, v in row.items() if k != "t_s"]  # fmt: skip
        lines.append(f"  t = {row['t_s']:.3f} s: " + ", ".join(parts))
    return lines


def _times(values: Sequence[float], limit: int = 8) -> str:
    text = ", ".join(f"{t:.3f}" for t in values[:limit])
    return text + (f", ... ({len(values)} in all)" if len(values) > limit else "")
