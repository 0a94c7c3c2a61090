"""The node graph's topics and their message types (``/work/shared/DESIGN.md``, "Topics",
and ``tracked_ems.nodes.common``), as the bag tools see them: what the recorder subscribes
by default, what the player feeds back in, what offline replay needs. Kept free of rclpy
so offline tools can import it; a test holds the names equal to ``nodes.common``'s."""

from __future__ import annotations

import importlib
from typing import Any

GRAPH_TOPICS: dict[str, str] = {
    "/planning/local_path": "nav_msgs/msg/Path",
    "/planning/local_path_speed_limits": "sensor_msgs/msg/PointCloud2",
    "/vehicle/odom": "nav_msgs/msg/Odometry",
    "/vehicle/battery": "sensor_msgs/msg/BatteryState",
    "/vehicle/genset_state": "tracked_ems_msgs/msg/GensetState",
    "/planning/speed_profile": "tracked_ems_msgs/msg/SpeedProfile",
    "/ems/velocity_forecast": "tracked_ems_msgs/msg/VelocityForecast",
    "/ems/genset_setpoint": "tracked_ems_msgs/msg/GensetSetpoint",
    "/ems/decision": "tracked_ems_msgs/msg/EmsDecision",
    "/diagnostics": "diagnostic_msgs/msg/DiagnosticArray",
    "/clock": "rosgraph_msgs/msg/Clock",
}

# What the vehicle (or the plant simulator) feeds the graph: the player's default topics
# and what offline replay reads. The speed limits are optional (only paths with limits).
INPUT_TOPICS: tuple[str, ...] = (
    "/planning/local_path",
    "/planning/local_path_speed_limits",
    "/vehicle/odom",
    "/vehicle/battery",
    "/vehicle/genset_state",
)
OPTIONAL_INPUT_TOPICS: frozenset[str] = frozenset({"/planning/local_path_speed_limits"})
REQUIRED_INPUT_TOPICS: tuple[str, ...] = tuple(t for t in INPUT_TOPICS if t not in OPTIONAL_INPUT_TOPICS)

# Published transient-local by the graph (nodes.common QOS_LATCHED): the recorder subscribes
# them transient-local from the start, so a path sent before it matched is still recorded.
LATCHED_TOPICS: frozenset[str] = frozenset({"/planning/local_path", "/planning/local_path_speed_limits"})

SETPOINT_TOPIC = "/ems/genset_setpoint"
DECISION_TOPIC = "/ems/decision"
CLOCK_TOPIC = "/clock"

# ROS infrastructure topics every node has; auto-discovery leaves them out.
INFRASTRUCTURE_TOPICS: tuple[str, ...] = ("/rosout", "/parameter_events")


def message_class(msgtype: str) -> Any:
    """The generated (rclpy) Python class of ``pkg/msg/Name``; imported on first use."""
    package, _, name = msgtype.split("/")
    return getattr(importlib.import_module(f"{package}.msg"), name)
