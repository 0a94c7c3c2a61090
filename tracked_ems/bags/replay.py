"""Offline replay: the graph's speed_planner, velocity_predictor and ems nodes run headless
on a bag's recorded inputs, much faster than real time, and what the EMS would have sent
is compared with the setpoints recorded in the bag.

Headless means the node classes of ``tracked_ems.ros.nodes`` themselves (so every callback,
conversion, fallback and parameter is the live one), with ``publish`` captured instead of
sent and DDS discovery off: nothing reaches a network, no timer ever fires (nothing
spins), and the bag's messages are handed to the nodes' subscription callbacks in the
bag's order. Outputs go to the subscribing nodes first-in first-out, as the live graph
delivers them: every node sees a message before the reactions to it. The lockstep graph
decides each period once its inputs of that instant are in, so the offline order gives
the live decisions; only the live wall-clock timeouts (a node deciding without an input
that came late) have no offline counterpart.

Inputs are the vehicle's topics (``REQUIRED_INPUT_TOPICS``, the speed limits when
present), and for a speed-trace recording (no local path) the recorded speed profile,
which then comes from the vehicle side too.
"""

from __future__ import annotations

import math
import os
import sys
import time
from collections import Counter, deque
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from tracked_ems.bags.reader import BagReader, RawMessage
from tracked_ems.errors import InputError
from tracked_ems.ros.topics import (
    GRAPH_TOPICS,
    INPUT_TOPICS,
    REQUIRED_INPUT_TOPICS,
    TOPIC_DECISION,
    TOPIC_SETPOINT,
    message_class,
)

PROFILE_TOPIC = "/planning/speed_profile"
PATH_TOPIC = "/planning/local_path"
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


@dataclass(frozen=True)
class Setpoint:
    t_s: float
    engine_speed_rpm: float
    generator_torque_nm: float
    genset_power_w: float
    mode: str
    reason: str = ""


@dataclass
class ReplayResult:
    bag: str
    inputs: dict[str, int]
    setpoints: list[Setpoint]
    decisions: list[Any]  # EmsDecision messages, one per setpoint stamp
    bag_span_s: float
    wall_s: float
    loop_wall_s: float
    truncation: str = ""
    warnings: dict[str, int] = field(default_factory=dict)
    comparison: dict[str, Any] | None = None

    def metrics(self) -> dict[str, Any]:
        solve = np.array([float(d.solve_time_s) for d in self.decisions]) if self.decisions else np.zeros(0)
        power = np.array([s.genset_power_w for s in self.setpoints])
        dt = float(self.decisions[0].dt_s) if self.decisions else 0.0
        return {
            "steps": len(self.setpoints),
            "modes": dict(sorted(Counter(s.mode for s in self.setpoints).items())),
            "solve_time_p50_s": float(np.median(solve)) if solve.size else 0.0,
            "solve_time_p99_s": float(np.percentile(solve, 99)) if solve.size else 0.0,
            "solve_time_max_s": float(solve.max()) if solve.size else 0.0,
            "over_budget": int(sum(bool(d.over_budget) for d in self.decisions)),
            "genset_energy_kwh": float(power.sum() * dt / 3.6e6) if power.size else 0.0,
            "genset_power_mean_w": float(power.mean()) if power.size else 0.0,
        }

    def to_json(self) -> dict[str, Any]:
        columns = {
            "t_s": [s.t_s for s in self.setpoints],
            **{name: [getattr(s, name) for s in self.setpoints] for name in SETPOINT_FIELDS},
            "mode": [s.mode for s in self.setpoints],
        }
        out: dict[str, Any] = {
            "bag": self.bag,
            "truncated": self.truncation or None,
            "inputs": self.inputs,
            "duration_s": self.bag_span_s,
            "wall_s": self.wall_s,
            "loop_wall_s": self.loop_wall_s,
            "real_time_factor": self.bag_span_s / self.loop_wall_s if self.loop_wall_s > 0 else None,
            "metrics": self.metrics(),
            "node_warnings": self.warnings,
            "setpoints": columns,
        }
        if self.comparison is not None:
            out["compare"] = self.comparison
        return out


# ---------------------------------------------------------------------- the headless graph
class HeadlessGraph:
    """speed_planner, velocity_predictor and ems in this process, wired by topic, offline.

    ``ros_args`` are ROS command-line arguments for the nodes (``-p ems:mpc.horizon_steps:=4``).
    Use as a context manager; it owns rclpy's default context while open.
    """

    def __init__(self, ros_args: Sequence[str] = ()) -> None:
        import rclpy
        from rclpy.exceptions import ParameterException
        from rclpy.signals import SignalHandlerOptions
        from rclpy.utilities import ok, try_shutdown

        from tracked_ems.ros.nodes.ems_node import EmsNode
        from tracked_ems.ros.nodes.speed_planner_node import SpeedPlannerNode
        from tracked_ems.ros.nodes.velocity_predictor_node import VelocityPredictorNode

        if ok():
            raise RuntimeError("HeadlessGraph needs rclpy's default context for itself (already initialised)")
        os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "OFF"  # belt and braces: publish is captured anyway
        rclpy.init(args=["replay", "--ros-args", *ros_args], signal_handler_options=SignalHandlerOptions.NO)
        self.queue: deque[tuple[str, Any]] = deque()
        self.outputs: dict[str, list[Any]] = {}  # what the nodes published, by topic
        queue, outputs = self.queue, self.outputs

        def capture(node: Any, publisher: Any, msg: Any) -> None:
            queue.append((publisher.topic_name, msg))
            outputs.setdefault(publisher.topic_name, []).append(msg)

        try:
            self.nodes = [type(f"Headless{cls.__name__}", (cls,), {"publish": capture})() for cls in
                          (SpeedPlannerNode, VelocityPredictorNode, EmsNode)]  # fmt: skip
        except ParameterException as exc:  # a --set value out of range or of the wrong type
            try_shutdown()
            raise InputError(str(exc)) from None
        except Exception:
            try_shutdown()
            raise
        try:
            _check_overrides(ros_args, self.nodes)
        except InputError:
            try_shutdown()
            raise
        torch = sys.modules.get("torch")
        if torch is not None:  # one small forward pass per step: extra threads only contend (2 cores)
            torch.set_num_threads(1)
        self.routes: dict[str, list[Callable[[Any], None]]] = {}
        for node in self.nodes:
            for sub in node.subscriptions:
                self.routes.setdefault(sub.topic_name, []).append(sub.callback)

    def feed(self, topic: str, msg: Any) -> None:
        """Deliver ``msg`` on ``topic`` and everything it causes, first in first out."""
        self.queue.append((topic, msg))
        while self.queue:
            name, item = self.queue.popleft()
            for callback in self.routes.get(name, ()):
                callback(item)

    def warnings(self) -> dict[str, int]:
        """The nodes' warning and error counters (what they would have logged)."""
        out: dict[str, int] = {}
        for node in self.nodes:
            for key, n in node.counters.items():
                if key.startswith(("warnings.", "errors")):
                    out[f"{node.get_name()}.{key}"] = n
        return out

    def close(self) -> None:
        from rclpy.utilities import try_shutdown

        for node in self.nodes:
            node.stopping = True
            node.destroy_node()
        try_shutdown()

    def __enter__(self) -> HeadlessGraph:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()


def _check_overrides(ros_args: Sequence[str], nodes: Sequence[Any]) -> None:
    """Every ``-p node:param:=value`` names one of ``nodes`` and a parameter it declares."""
    from tracked_ems.ros.node import undeclared_overrides

    by_name = {node.get_name(): node for node in nodes}
    for flag, item in zip(ros_args, ros_args[1:]):
        target = item.split(":=", 1)[0].rpartition(":")[0] if flag == "-p" else ""
        if target and target not in by_name:
            raise InputError(f"{item}: no node {target} in the replay (nodes: {', '.join(sorted(by_name))})")
    for name, node in by_name.items():
        if ignored := undeclared_overrides(node):
            raise InputError(f"{name} has no parameter {', '.join(ignored)}")


# ---------------------------------------------------------------------- replay
def replay_inputs(reader: BagReader) -> tuple[str, ...]:
    """The topics of ``reader`` fed to the graph (see the module docstring)."""
    topics = reader.topics
    chosen = [t for t in INPUT_TOPICS if t in topics]
    if PATH_TOPIC not in topics and PROFILE_TOPIC in topics:
        chosen.append(PROFILE_TOPIC)  # a speed-trace recording: the vehicle side sent the plan
    return tuple(chosen)


def replay_bag(
    path: str | Path,
    *,
    ros_args: Sequence[str] = (),
    compare: bool = False,
    tolerance: Tolerance | None = None,
) -> ReplayResult:
    """Replay ``path`` through the headless graph; with ``compare`` also diff the setpoints."""
    started = time.perf_counter()
    reader = BagReader(path)
    required = {t: GRAPH_TOPICS[t] for t in REQUIRED_INPUT_TOPICS if t != PATH_TOPIC}
    if PROFILE_TOPIC not in reader.topics or PATH_TOPIC in reader.topics:
        required[PATH_TOPIC] = GRAPH_TOPICS[PATH_TOPIC]
    reader.require(required)
    if compare:
        reader.require({TOPIC_SETPOINT: GRAPH_TOPICS[TOPIC_SETPOINT]})
    inputs = replay_inputs(reader)
    for topic in inputs:
        if reader.topics[topic].msgtype != GRAPH_TOPICS[topic]:
            raise InputError(
                f"{path}: topic {topic} has type {reader.topics[topic].msgtype}, expected {GRAPH_TOPICS[topic]}"
            )
    classes = {t: message_class(GRAPH_TOPICS[t]) for t in inputs}
    counts = dict.fromkeys(inputs, 0)
    with HeadlessGraph(ros_args) as graph:
        from rclpy.serialization import deserialize_message

        loop_started = time.perf_counter()
        for raw in reader.raw_messages(inputs):
            graph.feed(raw.topic, deserialize_message(raw.data, classes[raw.topic]))
            counts[raw.topic] += 1
        loop_wall = time.perf_counter() - loop_started
        setpoints, decisions = _first_per_stamp(
            graph.outputs.get(TOPIC_SETPOINT, []), graph.outputs.get(TOPIC_DECISION, [])
        )
        warnings = graph.warnings()
    result = ReplayResult(
        bag=str(path),
        inputs=counts,
        setpoints=setpoints,
        decisions=decisions,
        bag_span_s=(reader.end_ns - reader.start_ns) / 1e9,
        wall_s=0.0,
        loop_wall_s=loop_wall,
        truncation=reader.truncation_note(),
        warnings=warnings,
    )
    if compare:
        recorded = recorded_setpoints(reader.raw_messages([TOPIC_SETPOINT]))
        result.comparison = compare_setpoints(recorded, setpoints, tolerance or Tolerance())
    result.wall_s = time.perf_counter() - started
    return result


def _stamp_s(msg: Any) -> float:
    return float(msg.header.stamp.sec) + 1e-9 * float(msg.header.stamp.nanosec)


def _setpoint(msg: Any) -> Setpoint:
    from tracked_ems.ems.strategy import Mode

    mode = (
        Mode(int(msg.mode)).name.lower() if int(msg.mode) in {m.value for m in Mode} else str(int(msg.mode))
    )
    return Setpoint(_stamp_s(msg), float(msg.engine_speed_rpm), float(msg.generator_torque_nm),
                    float(msg.genset_power_w), mode, str(msg.mode_reason))  # fmt: skip


def _first_per_stamp(
    setpoint_msgs: Iterable[Any], decision_msgs: Iterable[Any]
) -> tuple[list[Setpoint], list[Any]]:
    """Setpoints (and their decisions) once per stamp: the EMS resends a period's setpoint when
    its inputs are sent again; the first one is the decision."""
    setpoints: dict[float, Setpoint] = {}
    for msg in setpoint_msgs:
        setpoints.setdefault(round(_stamp_s(msg), 9), _setpoint(msg))
    decisions: dict[float, Any] = {}
    for msg in decision_msgs:
        decisions.setdefault(round(_stamp_s(msg), 9), msg)
    ordered = sorted(setpoints)
    return [setpoints[t] for t in ordered], [decisions[t] for t in ordered if t in decisions]


def recorded_setpoints(messages: Iterable[RawMessage]) -> list[Setpoint]:
    """The bag's /ems/genset_setpoint, once per stamp (first kept)."""
    from rclpy.serialization import deserialize_message

    cls = message_class(GRAPH_TOPICS[TOPIC_SETPOINT])
    return _first_per_stamp((deserialize_message(m.data, cls) for m in messages), ())[0]


def compare_setpoints(
    recorded: Sequence[Setpoint], replayed: Sequence[Setpoint], tol: Tolerance
) -> dict[str, Any]:
    """Match by stamp; per field the largest difference, and the first differences, readable."""
    rec = {round(s.t_s, 6): s for s in recorded}
    rep = {round(s.t_s, 6): s for s in replayed}
    common = sorted(rec.keys() & rep.keys())
    max_diff = {name: 0.0 for name in SETPOINT_FIELDS}
    differences: list[dict[str, Any]] = []
    mode_mismatches = 0
    for t in common:
        a, b = rec[t], rep[t]
        row: dict[str, Any] = {}
        for name in SETPOINT_FIELDS:
            diff = abs(getattr(a, name) - getattr(b, name))
            max_diff[name] = max(max_diff[name], diff)
            if diff > getattr(tol, name):
                row[name] = {"recorded": getattr(a, name), "replayed": getattr(b, name)}
        if a.mode != b.mode:
            mode_mismatches += 1
            row["mode"] = {"recorded": a.mode, "replayed": b.mode}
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
