"""ROS parameters of the nodes: core dataclasses exposed field by field, with descriptors.

A node exposes a frozen dataclass (``PlannerParams``, ``MpcParams``, ...) as parameters
``<prefix><field>``: defaults come from ``config/*.yaml`` through the core loaders, so a node
started without ``--params-file`` behaves like the offline loop; each parameter's descriptor
(type, range, description, read-only, choices) is derived from its field's ``param(...)``
declaration (``tracked_ems.params``); the dataclass's own ``__post_init__`` validates the whole
set, at start and on every runtime set (the node's on-set callback rejects a change it refuses).
rclpy enforces the ranges itself.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any, Generic, TypeVar

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType
from rclpy.exceptions import ParameterUninitializedException
from rclpy.node import Node
from rclpy.parameter import Parameter

from tracked_ems.config import from_mapping, load_params
from tracked_ems.ems.dp import DpGrid
from tracked_ems.ems.mpc import MpcParams
from tracked_ems.ems.rule import RuleParams
from tracked_ems.ems.supervisor import SupervisorParams
from tracked_ems.errors import InputError
from tracked_ems.params import ParamInfo, check_ranges, param, param_infos
from tracked_ems.planning.params import PlannerParams
from tracked_ems.prediction.params import PredictorParams
from tracked_ems.ros.topics import INFRASTRUCTURE_TOPICS, INPUT_TOPICS

T = TypeVar("T")

ParamSpec = ParamInfo  # the name the node base's signature still uses

_INT_MAX = 2**63 - 1  # ROS integers are int64


@dataclass(frozen=True)
class NodeTiming:
    """Wall-clock waits of a node (section ``node`` of ``config/ems.yaml`` and ``config/velocity_predictor.yaml``)."""

    input_wait_s: float = param(0.3, unit="s", lo=0.0, hi=600.0,
                                description="wall time to wait for a period's input, then go on without it")
    startup_wait_s: float = param(30.0, unit="s", lo=0.0, hi=3600.0,
                                  description="the same before the first input (discovery, model loading)")
    diagnostics_period_s: float = param(1.0, unit="s", lo=1e-2, hi=3600.0,
                                        description="/diagnostics period (wall clock)")

    def __post_init__(self) -> None:
        check_ranges(self, "node")


@dataclass(frozen=True)
class LifecycleParams:
    """The lifecycle of a managed node (speed planner, predictor, energy planner, EMS); set with -p."""

    autostart: bool = param(True, unit="", read_only=True,
                            description="configure and activate at start; false: stay unconfigured until a "
                                        "lifecycle manager calls change_state (scripts/launch_graph.sh, nav2's)")


@dataclass(frozen=True)
class PlantSimParams:
    """The plant-simulator node (``config/plant_sim.yaml``)."""

    scenario: str = param("default", unit="", read_only=True, description="scenario CSV or a bundled name")
    seed: int = param(0, unit="", lo=0, hi=2**31 - 1, read_only=True,
                      description="seed of the drive's disturbances (as `tracked-ems simulate --seed`)")
    laps: int = param(1, unit="", lo=1, hi=10_000, read_only=True, description="laps of a closed path")
    dt_s: float = param(1.0, unit="s", lo=1e-3, hi=60.0, read_only=True,
                        description="plant / control step (= the EMS control period)")
    horizon_steps: int = param(0, unit="steps", lo=0, hi=1000, read_only=True,
                               description="plan steps of the driver (a speed trace's plan); 0 = as `simulate`, "
                                           "max(predictor, MPC horizon); 1 is refused")
    rate: float = param(10.0, unit="", lo=0.0, hi=1e4,
                        description="sim-time speed-up over wall time; 0 = as fast as the lockstep allows")
    duration_s: float = param(0.0, unit="s", lo=0.0, hi=1e7,
                              description="stop after this much sim time; 0 = at the end of the scenario")
    follow_planner: bool = param(True, unit="", description="the vehicle follows /planning/speed_profile "
                                                            "(false: the driver's own plan)")
    step_timeout_s: float = param(2.0, unit="s", lo=1e-3, hi=3600.0,
                                  description="wall time to wait for the period's setpoint, then step with the last")
    startup_wait_s: float = param(60.0, unit="s", lo=0.0, hi=3600.0,
                                  description="the same for the first step (nodes starting, discovery)")
    profile_wait_s: float = param(0.5, unit="s", lo=0.0, hi=3600.0,
                                  description="wall time to wait for the period's profile after its setpoint")
    republish_s: float = param(0.5, unit="s", lo=1e-3, hi=3600.0,
                               description="re-send the period's inputs this often while waiting (late joiners)")
    path_ahead_m: float = param(300.0, unit="m", lo=1.0, hi=1e6, read_only=True,
                                description="local path ahead of the vehicle (> speed_planner window_m + "
                                            "path_republish_m)")
    path_behind_m: float = param(10.0, unit="m", lo=0.0, hi=1e4, read_only=True,
                                 description="local path behind the vehicle")
    path_republish_m: float = param(50.0, unit="m", lo=0.1, hi=1e6, read_only=True,
                                    description="send a new local path after driving this far")
    frame_id: str = param("map", unit="", read_only=True, description="frame of the path and odometry")
    output_dir: str = param("", unit="",
                            description="write summary.json and trace.csv here at the end; empty = none")
    diagnostics_period_s: float = param(1.0, unit="s", lo=1e-2, hi=3600.0,
                                        description="/diagnostics period (wall clock)")
    wait_for_nodes: tuple[str, ...] = param((), unit="", read_only=True,
                                            description="before step 0, wait until these nodes (the bag recorder) "
                                                        "subscribe to every topic plant_sim publishes, matched; "
                                                        "startup_wait_s at most")
    setpoint_source_node: str = param("ems", unit="", read_only=True,
                                      description="apply /ems/genset_setpoint only from this node's publisher "
                                                  "(a name, or /namespace/name); others are ignored and counted")

    def __post_init__(self) -> None:
        check_ranges(self, "plant_sim")
        if not self.scenario:
            raise InputError("plant_sim.scenario is empty")
        if not self.setpoint_source_node.strip("/"):
            raise InputError("plant_sim.setpoint_source_node is empty")
        if self.horizon_steps == 1:
            raise InputError("plant_sim.horizon_steps must be 0 or >= 2, got 1")


@dataclass(frozen=True)
class BagPlayerParams:
    """The bag player node (``bag_player``; no config file: defaults here, set with -p)."""

    bag: str = param("", unit="", read_only=True, description="bag folder or .mcap file to play (required)")
    topics: tuple[str, ...] = param(INPUT_TOPICS, unit="", read_only=True,
                                    description="topics to publish (the speed limits only if the bag has them)")
    rate: float = param(1.0, unit="", lo=0.01, hi=1000.0, read_only=True, description="bag seconds per wall second")
    start_offset_s: float = param(0.0, unit="s", lo=0.0, hi=1e7, read_only=True,
                                  description="start, after the first message")
    end_offset_s: float = param(0.0, unit="s", lo=0.0, hi=1e7, read_only=True,
                                description="end, after the first message; 0 = to the end")
    clock: bool = param(True, unit="", read_only=True,
                        description="publish /clock (also stepped to each message's time just before it)")
    clock_hz: float = param(100.0, unit="1/s", lo=1.0, hi=1000.0, read_only=True,
                            description="/clock rate between messages (wall)")
    keep_spacing: bool = param(True, unit="", read_only=True,
                               description="after a stall, delay the schedule (false: catch up as ros2 bag play)")
    wait_for_subscribers_s: float = param(5.0, unit="s", lo=0.0, hi=600.0, read_only=True,
                                          description="start once every topic has a subscriber, or after this")
    wait_for_nodes: tuple[str, ...] = param((), unit="", read_only=True,
                                            description="also wait until these nodes subscribe and every "
                                                        "subscription is matched")

    def __post_init__(self) -> None:
        check_ranges(self, "bag_player")


@dataclass(frozen=True)
class BagRecorderParams:
    """The bag recorder node (``bag_recorder``; no config file: defaults here, set with -p)."""

    output: str = param("", unit="", read_only=True, description="bag folder to create; empty = bag_<date>_<time>")
    topics: tuple[str, ...] = param((), unit="", read_only=True,
                                    description="topics to record; empty: graph topics + discovered ones")
    exclude_topics: tuple[str, ...] = param(INFRASTRUCTURE_TOPICS, unit="", read_only=True,
                                            description="topics never recorded")
    queue_depth: int = param(1000, unit="", lo=1, hi=100_000, read_only=True, description="subscription queue depth")
    discovery_period_s: float = param(0.5, unit="s", lo=0.05, hi=10.0, read_only=True,
                                      description="graph discovery period")
    flush_period_s: float = param(1.0, unit="s", lo=0.0, hi=60.0, read_only=True,
                                  description="write chunks every this long; 0 = off")

    def __post_init__(self) -> None:
        check_ranges(self, "bag_recorder")


def load_plant_sim_params() -> PlantSimParams:
    return load_params(PlantSimParams, "plant_sim")


def load_node_timing(node: str) -> NodeTiming:
    """A node's waits: section ``node`` of ``config/<node>.yaml``."""
    return load_params(NodeTiming, node, section="node")


def load_ems_timing() -> NodeTiming:
    return load_node_timing("ems")


# The call sites' tables, derived from the field declarations (the descriptors ignore them).
PLANNER_SPECS = param_infos(PlannerParams)
PREDICTOR_SPECS = param_infos(PredictorParams)
MPC_SPECS = param_infos(MpcParams)
RULE_SPECS = param_infos(RuleParams)
DP_GRID_SPECS = param_infos(DpGrid)
SUPERVISOR_SPECS = param_infos(SupervisorParams)
TIMING_SPECS = param_infos(NodeTiming)
PLANT_SIM_SPECS = param_infos(PlantSimParams)
PLAYER_SPECS = param_infos(BagPlayerParams)
RECORDER_SPECS = param_infos(BagRecorderParams)


def descriptor(name: str, value: Any, info: ParamInfo) -> ParameterDescriptor:
    """The ROS descriptor of one parameter: its type from the default, range, description."""
    text = f"{info.description} [{info.unit}]" if info.unit else info.description
    d = ParameterDescriptor(name=name, description=text, read_only=info.read_only)
    if isinstance(value, bool):
        d.type = ParameterType.PARAMETER_BOOL
    elif isinstance(value, int):
        d.type = ParameterType.PARAMETER_INTEGER
        if info.lo is not None or info.hi is not None:
            lo = -_INT_MAX if info.lo is None else int(info.lo) + (1 if info.lo_open else 0)
            hi = _INT_MAX if info.hi is None else int(info.hi)
            d.integer_range = [IntegerRange(from_value=lo, to_value=hi, step=1)]
    elif isinstance(value, float):
        d.type = ParameterType.PARAMETER_DOUBLE
        if info.lo is not None or info.hi is not None:
            # ROS ranges are closed: an open lower bound becomes the next double above it
            lo_f = -sys.float_info.max if info.lo is None else float(info.lo)
            if info.lo_open:
                lo_f = math.nextafter(lo_f, math.inf)
            hi_f = sys.float_info.max if info.hi is None else float(info.hi)
            d.floating_point_range = [FloatingPointRange(from_value=lo_f, to_value=hi_f, step=0.0)]
    elif isinstance(value, tuple):  # tuple[str, ...] fields (topic and node names)
        d.type = ParameterType.PARAMETER_STRING_ARRAY
    else:
        d.type = ParameterType.PARAMETER_STRING
    if info.choices:
        d.additional_constraints = f"one of: {', '.join(info.choices)}"
    return d


class DataclassParameters(Generic[T]):
    """The fields of a core dataclass as ROS parameters ``<prefix><field>`` of ``node``.

    ``specs`` is accepted for the call sites and ignored: each field's declaration is the source.
    """

    def __init__(self, node: Node, cls: type[T], defaults: T, specs: Mapping[str, ParamInfo] | None = None,
                 prefix: str = "") -> None:
        self.node, self.cls, self.prefix = node, cls, prefix
        infos = param_infos(cls)
        self.names = {f"{prefix}{f.name}": f.name for f in fields(cls)}  # type: ignore[arg-type]
        for full, name in self.names.items():
            value = getattr(defaults, name)
            # rclpy cannot type an empty list from its value: declare it typed, unset.
            declared = (list(value) or Parameter.Type.STRING_ARRAY) if isinstance(value, tuple) else value
            node.declare_parameter(full, declared, descriptor(full, value, infos[name]))
        self.value: T = self.build({})

    def owns(self, name: str) -> bool:
        return name in self.names

    def build(self, changed: Mapping[str, Any]) -> T:
        """The dataclass from the current parameters with ``changed`` applied; ValueError if invalid."""
        data = {name: changed[full] if full in changed else self._current(full)
                for full, name in self.names.items()}
        where = f"{self.node.get_name()} parameters" + (f" {self.prefix}" if self.prefix else "")
        return from_mapping(self.cls, data, where)

    def _current(self, full: str) -> Any:
        try:
            return self.node.get_parameter(full).value
        except ParameterUninitializedException:  # an empty string array left unset
            return ()
