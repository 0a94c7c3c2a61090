"""Offline replay: the graph's speed_planner, velocity_predictor and ems nodes run headless
(:class:`tracked_ems.replay.headless.HeadlessGraph`) on a bag's recorded inputs, much faster
than real time, and what the EMS would have sent is compared with the setpoints recorded in
the bag (:mod:`tracked_ems.replay.compare`).

The bag's messages are fed in the bag's order. The lockstep graph decides each period once
its inputs of that instant are in, so the offline order gives the live decisions; only the
live wall-clock timeouts (a node deciding without an input that came late) have no offline
counterpart.

Inputs are the vehicle's topics (``REQUIRED_INPUT_TOPICS``, the speed limits when
present), and for a speed-trace recording (no local path) the recorded speed profile,
which then comes from the vehicle side too. A recording with the energy planner's charge plans
(/ems/charge_plan) feeds them to the EMS as recorded (the planner itself is not replayed); one
without replays the EMS on its terminal cost, as it ran then.

A field bag's own topic names are mapped onto ours with ``remap`` (the bag's name := ours, as
``ros2 bag play --remap``); its rates are its own (each node acts on what arrives, the EMS
decides once per control period of its clock, the bag's log time). A bag without recorded
setpoints (only the vehicle's inputs) replays all the same; ``compare`` then reports that
there was nothing to compare (``NOTHING_TO_COMPARE``) instead of failing.
"""

from __future__ import annotations

import time
from collections import Counter
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from tracked_ems.bags.reader import BagReader, RawMessage
from tracked_ems.replay.compare import (
    SETPOINT_FIELDS,
    Tolerance,
    compare_setpoints,
    decode,
    first_per_stamp,
    mode_name,
    recorded_setpoints,
    setpoint_values,
)
from tracked_ems.replay.headless import HeadlessGraph
from tracked_ems.ros.convert import SetpointSample, path_points_from_cdr
from tracked_ems.ros.topics import (
    GRAPH_TOPICS,
    INPUT_TOPICS,
    REQUIRED_INPUT_TOPICS,
    TOPIC_CHARGE_PLAN,
    TOPIC_DECISION,
    TOPIC_PATH,
    TOPIC_PROFILE,
    TOPIC_SETPOINT,
    message_class,
)

NOTHING_TO_COMPARE = "nothing recorded to compare"

# Inputs read straight from their CDR bytes into what the subscribing node's conversion takes
# (ros/convert.py), skipping rclpy's message objects: a local path is ~800 of them (5 ms).
CDR_VIEWS: dict[str, Callable[[bytes], Any]] = {TOPIC_PATH: path_points_from_cdr}


@dataclass
class ReplayResult:
    bag: str
    inputs: dict[str, int]
    setpoints: list[SetpointSample]
    decisions: list[Any]  # EmsDecision messages, one per setpoint stamp
    bag_span_s: float
    wall_s: float
    loop_wall_s: float
    truncation: str = ""
    warnings: dict[str, int] = field(default_factory=dict)
    comparison: dict[str, Any] | None = None
    remap: dict[str, str] = field(default_factory=dict)
    unused_remap: dict[str, str] = field(default_factory=dict)  # of topics the bag does not have

    def metrics(self) -> dict[str, Any]:
        solve = np.array([float(d.solve_time_s) for d in self.decisions]) if self.decisions else np.zeros(0)
        power = np.array([s.genset_power_w for s in self.setpoints])
        dt = float(self.decisions[0].dt_s) if self.decisions else 0.0
        return {
            "steps": len(self.setpoints),
            "modes": dict(sorted(Counter(mode_name(s) for s in self.setpoints).items())),
            "solve_time_p50_s": float(np.median(solve)) if solve.size else 0.0,
            "solve_time_p99_s": float(np.percentile(solve, 99)) if solve.size else 0.0,
            "solve_time_max_s": float(solve.max()) if solve.size else 0.0,
            "over_budget": int(sum(bool(d.over_budget) for d in self.decisions)),
            "genset_energy_kwh": float(power.sum() * dt / 3.6e6) if power.size else 0.0,
            "genset_power_mean_w": float(power.mean()) if power.size else 0.0,
        }

    def to_json(self) -> dict[str, Any]:
        values = [setpoint_values(s) for s in self.setpoints]
        columns = {
            "t_s": [s.t_s for s in self.setpoints],
            **{name: [v[name] for v in values] for name in SETPOINT_FIELDS},
            "mode": [mode_name(s) for s in self.setpoints],
        }
        out: dict[str, Any] = {
            "bag": self.bag,
            "remap": self.remap,
            "remap_unused": self.unused_remap,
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


def replay_inputs(reader: BagReader) -> tuple[str, ...]:
    """The topics of ``reader`` fed to the graph (see the module docstring)."""
    topics = reader.topics
    chosen = [t for t in INPUT_TOPICS if t in topics]
    if TOPIC_PATH not in topics and TOPIC_PROFILE in topics:
        chosen.append(TOPIC_PROFILE)  # a speed-trace recording: the vehicle side sent the plan
    if TOPIC_CHARGE_PLAN in topics:
        chosen.append(TOPIC_CHARGE_PLAN)  # the energy planner is not replayed: its recorded plans are inputs
    return tuple(chosen)


def has_recorded_setpoints(reader: BagReader) -> bool:
    info = reader.topics.get(TOPIC_SETPOINT)
    return info is not None and info.message_count > 0


def _check_inputs(reader: BagReader, compare: bool) -> tuple[str, ...]:
    """The bag has what the replay needs (and recorded setpoints, if any, of their type); its input topics."""
    required = {t: GRAPH_TOPICS[t] for t in REQUIRED_INPUT_TOPICS if t != TOPIC_PATH}
    if TOPIC_PROFILE not in reader.topics or TOPIC_PATH in reader.topics:
        required[TOPIC_PATH] = GRAPH_TOPICS[TOPIC_PATH]
    if compare and has_recorded_setpoints(reader):
        required[TOPIC_SETPOINT] = GRAPH_TOPICS[TOPIC_SETPOINT]
    reader.require(required)
    inputs = replay_inputs(reader)
    topics = reader.topics
    reader.require({t: GRAPH_TOPICS[t] for t in inputs if topics[t].message_count})  # the optional ones too
    return inputs


def decode_input(raw: RawMessage, cls: Any, bag: object) -> Any:
    """An input message as fed to the graph: its CDR view (``CDR_VIEWS``) where its bytes have that
    layout, else ``raw`` deserialised by rclpy (``decode``)."""
    view = CDR_VIEWS.get(raw.topic)
    msg = None if view is None else view(raw.data)
    return decode(raw, cls, bag) if msg is None else msg


def stamp_ns(msg: Any) -> int:
    return int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)


def replay_bag(
    path: str | Path,
    *,
    ros_args: Sequence[str] = (),
    compare: bool = False,
    tolerance: Tolerance | None = None,
    remap: Mapping[str, str] | None = None,
) -> ReplayResult:
    """Replay ``path`` (its topics renamed by ``remap``, the bag's name -> ours) through the
    headless graph; with ``compare`` also diff the setpoints, if the bag recorded any."""
    started = time.perf_counter()
    reader = BagReader(path, remap)
    inputs = _check_inputs(reader, compare)
    classes = {t: message_class(GRAPH_TOPICS[t]) for t in inputs}
    counts = dict.fromkeys(inputs, 0)
    # a charge plan made at t is in by the next period on the vehicle (the EMS waits for it when sim
    # time outran the planner, so its log time may be a period later): fed at its own stamp
    recorded_plans = reader.raw_messages([TOPIC_CHARGE_PLAN]) if TOPIC_CHARGE_PLAN in inputs else iter(())
    plans = sorted(((stamp_ns(m), m) for m in (decode(raw, classes[raw.topic], reader.path) for raw in recorded_plans)),
                   key=lambda item: item[0])
    with HeadlessGraph(ros_args) as graph:
        loop_started = time.perf_counter()
        for raw in reader.raw_messages([t for t in inputs if t != TOPIC_CHARGE_PLAN]):
            while plans and plans[0][0] < raw.time_ns:
                graph.feed(TOPIC_CHARGE_PLAN, plans.pop(0)[1])
                counts[TOPIC_CHARGE_PLAN] += 1
            graph.feed(raw.topic, decode_input(raw, classes[raw.topic], reader.path), raw.time_ns)
            counts[raw.topic] += 1
        loop_wall = time.perf_counter() - loop_started
        setpoints, decisions = first_per_stamp(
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
        remap=dict(reader.remap),
        unused_remap=dict(reader.unused_remap),
    )
    if compare and has_recorded_setpoints(reader):
        recorded = recorded_setpoints(reader.raw_messages([TOPIC_SETPOINT]), reader.path)
        result.comparison = {"status": "compared",
                             **compare_setpoints(recorded, setpoints, tolerance or Tolerance())}  # fmt: skip
    elif compare:
        result.comparison = {"status": NOTHING_TO_COMPARE, "recorded": 0, "replayed": len(setpoints),
                             "equal_within_tolerance": None}  # fmt: skip
    result.wall_s = time.perf_counter() - started
    return result
