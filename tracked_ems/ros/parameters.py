"""ROS parameters of the nodes: core dataclasses exposed field by field, with descriptors.

A node exposes a frozen dataclass (``PlannerParams``, ``MpcParams``, ...) as parameters
``<prefix><field>``: defaults come from ``config/*.yaml`` through the core loaders, so a node
started without ``--params-file`` behaves like the offline loop; each parameter gets a
descriptor with its type, range and a description (the tables below); the dataclass's own
``__post_init__`` validates the whole set, at start and on every runtime set (the node's
on-set callback rejects a change it refuses). rclpy enforces the ranges itself.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any, Generic, TypeVar

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType
from rclpy.exceptions import ParameterUninitializedException
from rclpy.node import Node
from rclpy.parameter import Parameter

from tracked_ems.config import from_mapping, load_params
from tracked_ems.errors import InputError
from tracked_ems.prediction.params import PREDICTOR_NAMES
from tracked_ems.ros.topics import INFRASTRUCTURE_TOPICS, INPUT_TOPICS

T = TypeVar("T")

BIG = 1e12


@dataclass(frozen=True)
class ParamSpec:
    description: str
    lo: float | None = None
    hi: float | None = None
    choices: tuple[str, ...] = ()
    read_only: bool = False


@dataclass(frozen=True)
class NodeTiming:
    """Wall-clock waits of a node (``config/ems.yaml`` section ``node`` for the EMS; defaults elsewhere)."""

    input_wait_s: float = 0.3  # wait this long for a period's input, then go on without it
    startup_wait_s: float = 30.0  # the same before the first input (discovery, model loading)
    diagnostics_period_s: float = 1.0

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if not (math.isfinite(value) and value >= 0.0):
                raise InputError(f"node.{f.name} must be >= 0, got {value!r}")
        if self.diagnostics_period_s <= 0.0:
            raise InputError(f"node.diagnostics_period_s must be > 0, got {self.diagnostics_period_s!r}")


@dataclass(frozen=True)
class PlantSimParams:
    """The plant-simulator node (``config/plant_sim.yaml``)."""

    scenario: str = "default"  # scenario CSV or a bundled name
    seed: int = 0  # seed of the drive's disturbances
    laps: int = 1  # laps of a closed path
    dt_s: float = 1.0  # plant / control step
    horizon_steps: int = 0  # plan steps of the driver (a trace's plan); 0 = as `simulate`: max(H_p, MPC horizon)
    rate: float = 10.0  # sim-time speed-up over wall time; 0 = as fast as the lockstep allows
    duration_s: float = 0.0  # stop after this much sim time; 0 = at the end of the scenario
    follow_planner: bool = True  # the vehicle follows /planning/speed_profile (else its own plan)
    step_timeout_s: float = 2.0  # wall time to wait for the period's setpoint, then step with the last one
    startup_wait_s: float = 60.0  # the same for the first step (nodes starting, discovery)
    profile_wait_s: float = 0.5  # wall time to wait for the period's profile after the setpoint
    republish_s: float = 0.5  # re-send the period's inputs while waiting (late joiners)
    path_ahead_m: float = 300.0  # local path length ahead of the vehicle (> planner window_m)
    path_behind_m: float = 10.0
    path_republish_m: float = 50.0  # send a new local path after driving this far
    frame_id: str = "map"
    output_dir: str = ""  # summary.json and trace.csv at the end; "" = none
    diagnostics_period_s: float = 1.0

    def __post_init__(self) -> None:
        if not self.scenario:
            raise InputError("plant_sim.scenario is empty")
        if self.laps < 1 or self.horizon_steps == 1 or self.horizon_steps < 0 or self.seed < 0:
            raise InputError("plant_sim: need laps >= 1, horizon_steps 0 or >= 2, seed >= 0")
        for name in ("dt_s", "step_timeout_s", "republish_s", "path_ahead_m", "path_republish_m",
                     "diagnostics_period_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise InputError(f"plant_sim.{name} must be > 0, got {value!r}")
        for name in ("rate", "duration_s", "startup_wait_s", "profile_wait_s", "path_behind_m"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise InputError(f"plant_sim.{name} must be >= 0, got {value!r}")


def load_plant_sim_params() -> PlantSimParams:
    return load_params(PlantSimParams, "plant_sim")


def load_ems_timing() -> NodeTiming:
    return load_params(NodeTiming, "ems", section="node")


_POS = 1e-9  # "> 0" as an inclusive range bound

PLANNER_SPECS = {
    "v_max_mps": ParamSpec("global speed limit (eq. 1) [m/s]", _POS, 50.0),
    "a_lat_max_mps2": ParamSpec("lateral acceleration limit (eq. 1) [m/s^2]", _POS, 20.0),
    "a_max_mps2": ParamSpec("longitudinal acceleration limit (eq. 2) [m/s^2]", _POS, 20.0),
    "d_max_mps2": ParamSpec("longitudinal deceleration limit, magnitude (eq. 2) [m/s^2]", _POS, 20.0),
    "j_max_mps3": ParamSpec("jerk limit (eq. 3) [m/s^3]", _POS, 100.0),
    "jerk_limit": ParamSpec("apply eq. 3 (false: time-optimal forward-backward profile)"),
    "v_min_curve_mps": ParamSpec("curve speed floor [m/s]", 0.0, 50.0),
    "window_m": ParamSpec("planning window ahead of the vehicle [m]", 1.0, 1e5),
    "grid_spacing_m": ParamSpec("longer path segments are subdivided to this [m]", 1e-3, 1e3),
    "dt_s": ParamSpec("sample time of the planned speed sequence [s]", 1e-3, 60.0),
    "horizon_steps": ParamSpec("planned speed sequence length", 1, 1000),
    "tolerance_mps": ParamSpec("fixpoint tolerance [m/s]", 1e-15, 1.0),
    "max_iterations": ParamSpec("eq. 1-3 iteration cap", 1, 1_000_000),
    "rate_hz": ParamSpec("replanning rate: at most one plan per 1/rate_hz of odometry time [Hz]", 1e-3, 1000.0),
    "path_noise_m": ParamSpec("path point noise (std) the curvature smoothing assumes [m]", 0.0, 10.0),
    "min_segment_m": ParamSpec("path points closer than this are merged [m]", 1e-6, 10.0),
}

PREDICTOR_SPECS = {
    "predictor": ParamSpec("velocity predictor", choices=PREDICTOR_NAMES),
    "history_steps": ParamSpec("H_h: past speed samples used", 1, 10_000),
    "horizon_steps": ParamSpec("H_p: forecast steps", 1, 1000),
    "dt_s": ParamSpec("sample time of history and forecast [s]", 1e-3, 60.0),
    "v_min_mps": ParamSpec("eq. 18 lower bound [m/s]", 0.0, 50.0),
    "v_max_mps": ParamSpec("eq. 18 upper bound [m/s]", _POS, 50.0),
    "exponential_theta": ParamSpec("exponential model decay per step", 0.0, 1.0),
    "weights_dir": ParamSpec("trained weights folder; empty = the shipped ones"),
}

MPC_SPECS = {
    "horizon_steps": ParamSpec("MPC horizon [steps]", 1, 1000),
    "cost": ParamSpec("MPC cost", choices=("terminal", "eq4")),
    "soc_points": ParamSpec("local SOC grid points", 3, 100_000),
    "charge_value_g_per_soc": ParamSpec("fuel value of one unit of SOC [g]; 0 = derived", 0.0, BIG),
    "soc_pull_g_per_soc2": ParamSpec("terminal cost: quadratic pull to the SOC target [g]", 0.0, BIG),
    "charge_value_gain_g_per_soc2_s": ParamSpec("terminal cost: integral SOC feedback on the charge value", 0.0,
                                                BIG),
    "w_fuel": ParamSpec("eq. 4: weight of fuel", 0.0, BIG),
    "w_soc_per_s": ParamSpec("eq. 4: weight of (SOC - target)^2 per second", 0.0, BIG),
    "report_plan": ParamSpec("roll the optimum out over the horizon for /ems/decision"),
}
RULE_SPECS = {"soc_gain_w": ParamSpec("rule: extra genset power per unit SOC below target [W]", 0.0, BIG)}
DP_GRID_SPECS = {
    "speed_points": ParamSpec("DP engine speed grid points", 2, 10_000),
    "power_points": ParamSpec("DP genset power levels", 2, 10_000),
}
SUPERVISOR_SPECS = {
    "control_period_s": ParamSpec("one decision per period [s]", 1e-3, 60.0, read_only=True),
    "forecast_timeout_periods": ParamSpec("older forecasts fall back to the rule [periods]", 0.0, 1000.0),
    "state_timeout_periods": ParamSpec("older odometry/battery/genset state: hold [periods]", 0.0, 1000.0),
    "hold_periods": ParamSpec("hold this long, then ramp to safe idle [periods]", 0.0, 1e6),
    "idle_torque_ramp_nm_per_s": ParamSpec("safe idle: generator torque ramp [N m/s]", 1e-3, 1e6),
    "solve_budget_s": ParamSpec("MPC solves slower than this are flagged best effort [s]", 1e-4, 60.0),
}
TIMING_SPECS = {
    "input_wait_s": ParamSpec("wall time to wait for a period's input before going on without it [s]", 0.0, 600.0),
    "startup_wait_s": ParamSpec("the same before the first input [s]", 0.0, 3600.0),
    "diagnostics_period_s": ParamSpec("/diagnostics period (wall clock) [s]", 1e-2, 3600.0),
}
PLANT_SIM_SPECS = {
    "scenario": ParamSpec("scenario CSV or bundled name", read_only=True),
    "seed": ParamSpec("seed of the drive's disturbances", 0, 2**31 - 1, read_only=True),
    "laps": ParamSpec("laps of a closed path", 1, 10_000, read_only=True),
    "dt_s": ParamSpec("plant / control step [s]", 1e-3, 60.0, read_only=True),
    "horizon_steps": ParamSpec("plan steps of the driver; 0 = max(predictor, MPC horizon)", 0, 1000, read_only=True),
    "rate": ParamSpec("sim-time speed-up over wall time; 0 = lockstep only", 0.0, 1e4),
    "duration_s": ParamSpec("stop after this much sim time; 0 = scenario end [s]", 0.0, 1e7),
    "follow_planner": ParamSpec("the vehicle follows /planning/speed_profile"),
    "step_timeout_s": ParamSpec("wait for the period's setpoint, then step with the last [s]", 1e-3, 3600.0),
    "startup_wait_s": ParamSpec("the same for the first step [s]", 0.0, 3600.0),
    "profile_wait_s": ParamSpec("wait for the period's profile after its setpoint [s]", 0.0, 3600.0),
    "republish_s": ParamSpec("re-send the period's inputs this often while waiting [s]", 1e-3, 3600.0),
    "path_ahead_m": ParamSpec("local path length ahead of the vehicle [m]", 1.0, 1e6, read_only=True),
    "path_behind_m": ParamSpec("local path length behind the vehicle [m]", 0.0, 1e4, read_only=True),
    "path_republish_m": ParamSpec("send a new local path after driving this far [m]", 0.1, 1e6, read_only=True),
    "frame_id": ParamSpec("frame of the path and odometry", read_only=True),
    "output_dir": ParamSpec("write summary.json and trace.csv here at the end; empty = none"),
    "diagnostics_period_s": ParamSpec("/diagnostics period (wall clock) [s]", 1e-2, 3600.0),
}


@dataclass(frozen=True)
class BagPlayerParams:
    """The bag player node (``bag_player``; no config file: defaults here, set with -p)."""

    bag: str = ""
    topics: tuple[str, ...] = INPUT_TOPICS
    rate: float = 1.0
    start_offset_s: float = 0.0
    end_offset_s: float = 0.0  # 0 = to the end
    clock: bool = True
    clock_hz: float = 100.0
    keep_spacing: bool = True
    wait_for_subscribers_s: float = 5.0
    wait_for_nodes: tuple[str, ...] = ()


PLAYER_SPECS = {
    "bag": ParamSpec("bag folder or .mcap file to play (required)", read_only=True),
    "topics": ParamSpec("topics to publish (the speed limits only if the bag has them)", read_only=True),
    "rate": ParamSpec("bag seconds per wall second", 0.01, 1000.0, read_only=True),
    "start_offset_s": ParamSpec("start, s after the first message", 0.0, 1e7, read_only=True),
    "end_offset_s": ParamSpec("end, s after the first message; 0 = end", 0.0, 1e7, read_only=True),
    "clock": ParamSpec("publish /clock (also stepped to each message's time just before it)", read_only=True),
    "clock_hz": ParamSpec("/clock rate between messages [1/s wall]", 1.0, 1000.0, read_only=True),
    "keep_spacing": ParamSpec("after a stall, delay the schedule (false: catch up as ros2 bag play)",
                              read_only=True),
    "wait_for_subscribers_s": ParamSpec("start once every topic has a subscriber, or after this [s]", 0.0, 600.0,
                                        read_only=True),
    "wait_for_nodes": ParamSpec("also wait until these nodes subscribe and every subscription is matched",
                                read_only=True),
}


@dataclass(frozen=True)
class BagRecorderParams:
    """The bag recorder node (``bag_recorder``; no config file: defaults here, set with -p)."""

    output: str = ""  # bag folder to create; "" = bag_<date>_<time>
    topics: tuple[str, ...] = ()  # () = the graph topics plus any discovered later
    exclude_topics: tuple[str, ...] = INFRASTRUCTURE_TOPICS
    queue_depth: int = 1000
    discovery_period_s: float = 0.5
    flush_period_s: float = 1.0  # 0 = never


RECORDER_SPECS = {
    "output": ParamSpec("bag folder to create; empty = bag_<date>_<time>", read_only=True),
    "topics": ParamSpec("topics to record; empty: graph topics + discovered ones", read_only=True),
    "exclude_topics": ParamSpec("topics never recorded", read_only=True),
    "queue_depth": ParamSpec("subscription queue depth", 1, 100_000, read_only=True),
    "discovery_period_s": ParamSpec("graph discovery period [s]", 0.05, 10.0, read_only=True),
    "flush_period_s": ParamSpec("write chunks every [s], 0 = off", 0.0, 60.0, read_only=True),
}


def descriptor(name: str, value: Any, spec: ParamSpec) -> ParameterDescriptor:
    """The ROS descriptor of one parameter: its type from the default, range, description."""
    d = ParameterDescriptor(name=name, description=spec.description, read_only=spec.read_only)
    if isinstance(value, bool):
        d.type = ParameterType.PARAMETER_BOOL
    elif isinstance(value, int):
        d.type = ParameterType.PARAMETER_INTEGER
        if spec.lo is not None and spec.hi is not None:
            d.integer_range = [IntegerRange(from_value=int(spec.lo), to_value=int(spec.hi), step=1)]
    elif isinstance(value, float):
        d.type = ParameterType.PARAMETER_DOUBLE
        if spec.lo is not None and spec.hi is not None:
            d.floating_point_range = [FloatingPointRange(from_value=float(spec.lo), to_value=float(spec.hi), step=0.0)]
    elif isinstance(value, tuple):  # tuple[str, ...] fields (topic and node names)
        d.type = ParameterType.PARAMETER_STRING_ARRAY
    else:
        d.type = ParameterType.PARAMETER_STRING
    if spec.choices:
        d.additional_constraints = f"one of: {', '.join(spec.choices)}"
    return d


class DataclassParameters(Generic[T]):
    """The fields of a core dataclass as ROS parameters ``<prefix><field>`` of ``node``."""

    def __init__(self, node: Node, cls: type[T], defaults: T, specs: Mapping[str, ParamSpec], prefix: str = "") -> None:
        self.node, self.cls, self.prefix = node, cls, prefix
        self.names = {f"{prefix}{f.name}": f.name for f in fields(cls)}  # type: ignore[arg-type]
        missing = sorted(set(self.names.values()) - set(specs))
        if missing:
            raise InputError(f"{cls.__name__}: no parameter description for {', '.join(missing)}")
        for full, name in self.names.items():
            value = getattr(defaults, name)
            # rclpy cannot type an empty list from its value: declare it typed, unset.
            declared = (list(value) or Parameter.Type.STRING_ARRAY) if isinstance(value, tuple) else value
            node.declare_parameter(full, declared, descriptor(full, value, specs[name]))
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
