"""The graph's topics: the only place their names, message types and QoS are written.

Nodes, bag tools, replay, benchmarks and tests import these names. QoS per topic
(DESIGN.md "Topics"); all reliable and keep-last, so a slow reader never blocks a writer:

- QOS_STATE (/vehicle/odom, /vehicle/battery, /vehicle/genset_state): volatile, depth 10. Not
  the best-effort sensor-data profile: it may drop samples, and the lockstep simulation, the
  predictor's history and the EMS's input ages need every one.
- QOS_LATCHED (/planning/route, /planning/route_speed_limits, /planning/local_path,
  /planning/local_path_speed_limits): transient local, depth 1: a node that (re)starts gets the
  current route and path at once.
- QOS_CHARGE_PLAN (/ems/charge_plan): as QOS_LATCHED (a restarted EMS gets the current plan), with
  automatic liveliness of lease CHARGE_PLAN_LEASE_S: a reader learns within the lease that the
  energy planner is gone, also when it was killed (its publisher stays discovered for DDS's
  participant lease, ~20 s, after a SIGKILL). A reader that asks for no lease (the recorder) matches.
- QOS_COMMAND (/planning/speed_profile, /ems/velocity_forecast, /ems/genset_setpoint,
  /ems/decision): volatile, depth 10: every plan, forecast and setpoint arrives; an old one is
  worthless to a late joiner.
- QOS_CLOCK (/clock): volatile, depth 1; matches rclpy's best-effort /clock reader.
- QOS_DIAGNOSTICS (/diagnostics): volatile, depth 10, as diagnostic_updater.
"""

from __future__ import annotations

import importlib
from typing import Any

from rclpy.duration import Duration
from rclpy.qos import DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile, ReliabilityPolicy

CHARGE_PLAN_LEASE_S = 1.0  # wall time: the energy planner's liveliness lease on /ems/charge_plan


def qos_profile(depth: int, *, transient_local: bool = False, reliable: bool = True,
                lease_s: float | None = None) -> QoSProfile:
    """A keep-last QoS: the graph's profiles below, and the bag tools' (a bag's offered QoS).
    ``lease_s``: automatic liveliness with this lease (None: the middleware's default, no lease)."""
    profile = QoSProfile(  # type: ignore[no-untyped-call]
        history=HistoryPolicy.KEEP_LAST, depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if transient_local else DurabilityPolicy.VOLATILE)
    if lease_s is not None:
        profile.liveliness = LivelinessPolicy.AUTOMATIC
        profile.liveliness_lease_duration = Duration(seconds=lease_s)
    return profile


QOS_STATE = qos_profile(10)
QOS_LATCHED = qos_profile(1, transient_local=True)
QOS_CHARGE_PLAN = qos_profile(1, transient_local=True, lease_s=CHARGE_PLAN_LEASE_S)
QOS_COMMAND = qos_profile(10)
QOS_CLOCK = qos_profile(1)
QOS_DIAGNOSTICS = qos_profile(10)

TOPIC_ROUTE = "/planning/route"
TOPIC_ROUTE_SPEED_LIMITS = "/planning/route_speed_limits"
TOPIC_PATH = "/planning/local_path"
TOPIC_SPEED_LIMITS = "/planning/local_path_speed_limits"
TOPIC_ODOM = "/vehicle/odom"
TOPIC_BATTERY = "/vehicle/battery"
TOPIC_GENSET_STATE = "/vehicle/genset_state"
TOPIC_PROFILE = "/planning/speed_profile"
TOPIC_FORECAST = "/ems/velocity_forecast"
TOPIC_SETPOINT = "/ems/genset_setpoint"
TOPIC_DECISION = "/ems/decision"
TOPIC_CHARGE_PLAN = "/ems/charge_plan"
TOPIC_DIAGNOSTICS = "/diagnostics"
TOPIC_CLOCK = "/clock"

# name -> (message type, QoS): every topic the graph publishes, what the recorder records.
GRAPH: dict[str, tuple[str, QoSProfile]] = {
    TOPIC_ROUTE: ("nav_msgs/msg/Path", QOS_LATCHED),
    TOPIC_ROUTE_SPEED_LIMITS: ("sensor_msgs/msg/PointCloud2", QOS_LATCHED),
    TOPIC_PATH: ("nav_msgs/msg/Path", QOS_LATCHED),
    TOPIC_SPEED_LIMITS: ("sensor_msgs/msg/PointCloud2", QOS_LATCHED),
    TOPIC_ODOM: ("nav_msgs/msg/Odometry", QOS_STATE),
    TOPIC_BATTERY: ("sensor_msgs/msg/BatteryState", QOS_STATE),
    TOPIC_GENSET_STATE: ("tracked_ems_msgs/msg/GensetState", QOS_STATE),
    TOPIC_PROFILE: ("tracked_ems_msgs/msg/SpeedProfile", QOS_COMMAND),
    TOPIC_FORECAST: ("tracked_ems_msgs/msg/VelocityForecast", QOS_COMMAND),
    TOPIC_SETPOINT: ("tracked_ems_msgs/msg/GensetSetpoint", QOS_COMMAND),
    TOPIC_DECISION: ("tracked_ems_msgs/msg/EmsDecision", QOS_COMMAND),
    TOPIC_CHARGE_PLAN: ("tracked_ems_msgs/msg/ChargePlan", QOS_CHARGE_PLAN),
    TOPIC_DIAGNOSTICS: ("diagnostic_msgs/msg/DiagnosticArray", QOS_DIAGNOSTICS),
    TOPIC_CLOCK: ("rosgraph_msgs/msg/Clock", QOS_CLOCK),
}
GRAPH_TOPICS: dict[str, str] = {name: msgtype for name, (msgtype, _qos_profile) in GRAPH.items()}

# What the vehicle (or the plant simulator) feeds the graph: the player's default topics
# and what offline replay reads. The speed limits are optional (only paths with limits). The route
# is not among them: offline replay runs no energy planner (the EMS replays without a charge plan).
INPUT_TOPICS: tuple[str, ...] = (TOPIC_PATH, TOPIC_SPEED_LIMITS, TOPIC_ODOM, TOPIC_BATTERY, TOPIC_GENSET_STATE)
OPTIONAL_INPUT_TOPICS: frozenset[str] = frozenset({TOPIC_SPEED_LIMITS})
REQUIRED_INPUT_TOPICS: tuple[str, ...] = tuple(topic for topic in INPUT_TOPICS if topic not in OPTIONAL_INPUT_TOPICS)

# Published transient-local: the recorder subscribes them transient-local from the start, so a
# path sent before it matched is still recorded.
LATCHED_TOPICS: frozenset[str] = frozenset(
    name for name, (_msgtype, qos) in GRAPH.items() if qos.durability == DurabilityPolicy.TRANSIENT_LOCAL)

# ROS infrastructure topics every node has; auto-discovery leaves them out.
INFRASTRUCTURE_TOPICS: tuple[str, ...] = ("/rosout", "/parameter_events")
# Every managed (lifecycle) node's ``/<node>/transition_event``: left out of recordings too.
LIFECYCLE_EVENT_SUFFIX = "/transition_event"


def qos_of(topic: str) -> QoSProfile:
    """The graph's QoS for ``topic``."""
    return GRAPH[topic][1]


def message_class(msgtype: str) -> Any:
    """The generated (rclpy) Python class of ``pkg/msg/Name``; imported on first use."""
    package, _, name = msgtype.split("/")
    return getattr(importlib.import_module(f"{package}.msg"), name)
