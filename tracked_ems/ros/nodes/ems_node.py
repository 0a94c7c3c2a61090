"""ems: the genset setpoint every control period, from the DP-based MPC or its fallbacks.

Subscribes /ems/velocity_forecast, /planning/speed_profile, /vehicle/odom, /vehicle/battery,
/vehicle/genset_state; publishes /ems/genset_setpoint and /ems/decision. A period's decision is
made when its forecast has arrived with the vehicle state and the speed profile of the same
instant (the plan beyond the predictor's steps; not waited for when no profiles come), or after
``node.input_wait_s`` of wall time with what there is. tracked_ems.ems.supervisor picks the
controller (MPC, rule, hold, safe idle); the demand forecast and road estimate are the offline
loop's functions (tracked_ems.ems.forecast). Parameters: mpc.*, rule.*, dp_grid.*,
supervisor.*, node.* of config/ems.yaml, 1:1 to the core dataclasses.
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import replace
from typing import Any

import numpy as np
from diagnostic_msgs.msg import DiagnosticStatus
from nav_msgs.msg import Odometry
from sensor_msgs.msg import BatteryState

from tracked_ems.config import load_params
from tracked_ems.ems.dp import DpGrid, load_dp_grid
from tracked_ems.ems.forecast import (
    RoadEstimate,
    demand_forecast_w,
    estimate_road,
    road_preview,
    step_distance_m,
)
from tracked_ems.ems.mpc import Mpc, MpcParams, load_mpc_params
from tracked_ems.ems.rule import PowerFollowingRule, RuleParams
from tracked_ems.ems.strategy import Decision, EmsInputs, Mode
from tracked_ems.ems.supervisor import (
    Directive,
    Supervisor,
    SupervisorParams,
    forecast_horizon_mps,
    load_supervisor_params,
)
from tracked_ems.errors import InputError
from tracked_ems.model.powertrain import load_powertrain
from tracked_ems.planning.resample import planned_speeds_mps
from tracked_ems.ros import convert, topics
from tracked_ems.ros.node import GraphNode, run_node
from tracked_ems.ros.parameters import (
    DP_GRID_SPECS,
    MPC_SPECS,
    RULE_SPECS,
    SUPERVISOR_SPECS,
    TIMING_SPECS,
    DataclassParameters,
    NodeTiming,
    load_ems_timing,
)
from tracked_ems_msgs.msg import EmsDecision, GensetSetpoint, GensetState, SpeedProfile, VelocityForecast

WATCHDOG_PERIOD_S = 0.02
TOL = convert.STAMP_TOLERANCE_S


class EmsNode(GraphNode):
    def __init__(self) -> None:
        super().__init__("ems")
        self.powertrain = load_powertrain()
        self.mpc_params = self.parameters(MpcParams, load_mpc_params(), MPC_SPECS, "mpc.")
        self.rule_params = self.parameters(RuleParams, load_params(RuleParams, "ems", section="rule"), RULE_SPECS,
                                           "rule.")
        self.grid = self.parameters(DpGrid, load_dp_grid(), DP_GRID_SPECS, "dp_grid.")
        self.sup_params = self.parameters(SupervisorParams, load_supervisor_params(), SUPERVISOR_SPECS, "supervisor.")
        self.timing = self.parameters(NodeTiming, load_ems_timing(), TIMING_SPECS, "node.")
        self.dt = self.sup_params.control_period_s
        self.build()
        lim = self.powertrain.params.limits
        self.supervisor = Supervisor(self.sup_params, lim.engine_speed_min_rpm, lim.engine_speed_rate_max_rpm_per_s)
        self.road = RoadEstimate(self.powertrain.params.vehicle.rolling_resistance, 0.0)
        self.odom: convert.OdomSample | None = None
        self.battery: convert.BatterySample | None = None
        self.genset: convert.GensetSample | None = None
        self.profile: convert.ProfileSample | None = None
        self.used_profile: convert.ProfileSample | None = None  # the profile of the last decision
        self.forecast: convert.ForecastSample | None = None
        self.forecast_error = ""
        self.previous: tuple[float, float] | None = None  # (stamp, speed) of the last decision's state
        self.last: tuple[float, GensetSetpoint, EmsDecision] | None = None
        self.due_since: float | None = None
        self.set_pub = self.create_publisher(GensetSetpoint, topics.TOPIC_SETPOINT, topics.QOS_COMMAND)
        self.dec_pub = self.create_publisher(EmsDecision, topics.TOPIC_DECISION, topics.QOS_COMMAND)
        for cls, topic, handler, qos in (
                (Odometry, topics.TOPIC_ODOM, self.on_odom, topics.QOS_STATE),
                (BatteryState, topics.TOPIC_BATTERY, self.on_battery, topics.QOS_STATE),
                (GensetState, topics.TOPIC_GENSET_STATE, self.on_genset, topics.QOS_STATE),
                (SpeedProfile, topics.TOPIC_PROFILE, self.on_profile, topics.QOS_COMMAND),
                (VelocityForecast, topics.TOPIC_FORECAST, self.on_forecast, topics.QOS_COMMAND)):
            self.subscribe(cls, topic, handler, qos)
        self.wall_timer(WATCHDOG_PERIOD_S, self.watchdog)
        self.set_status(DiagnosticStatus.WARN, "waiting for inputs")

    def build(self) -> None:
        self.mpc = Mpc(self.powertrain, self.mpc_params, self.grid, self.dt, self.rule_params)
        self.rule = PowerFollowingRule(self.powertrain.genset, self.rule_params)

    def apply_parameters(self, group: DataclassParameters[Any]) -> None:
        name = {MpcParams: "mpc_params", RuleParams: "rule_params", DpGrid: "grid", SupervisorParams: "sup_params",
                NodeTiming: "timing"}[group.cls]
        setattr(self, name, group.value)
        self.supervisor.params = self.sup_params
        self.build()

    # ---------------------------------------------------------------- inputs
    def _newer(self, old: float | None, new: float, what: str) -> None:
        if old is not None and new < old - TOL:
            raise InputError(f"{what} stamp {new:.3f} s is before the previous {old:.3f} s")

    def on_odom(self, msg: Odometry) -> None:
        sample = convert.odom_from_msg(msg)
        self._newer(None if self.odom is None else self.odom.t_s, sample.t_s, "odometry")
        self.odom = sample
        self.try_decide()

    def on_battery(self, msg: BatteryState) -> None:
        sample = convert.battery_from_msg(msg)
        self._newer(None if self.battery is None else self.battery.t_s, sample.t_s, "battery")
        self.battery = sample
        self.try_decide()

    def on_genset(self, msg: GensetState) -> None:
        sample = convert.genset_state_from_msg(msg)
        self._newer(None if self.genset is None else self.genset.t_s, sample.t_s, "genset state")
        self.genset = sample
        self.try_decide()

    def on_profile(self, msg: SpeedProfile) -> None:
        sample = convert.speed_profile_from_msg(msg)
        self._newer(None if self.profile is None else self.profile.t_s, sample.t_s, "speed profile")
        self.profile = sample
        self.try_decide()

    def on_forecast(self, msg: VelocityForecast) -> None:
        try:
            sample = convert.forecast_from_msg(msg)
            if abs(sample.dt_s - self.dt) > TOL:
                raise InputError(f"forecast dt_s {sample.dt_s} s != control period {self.dt} s")
            self._newer(None if self.forecast is None else self.forecast.t_s, sample.t_s, "forecast")
        except InputError as exc:
            self.forecast_error = str(exc)
            raise
        self.forecast, self.forecast_error = sample, ""
        if self.last is not None and abs(sample.t_s - self.last[0]) <= TOL:
            self.publish(self.set_pub, self.last[1])  # the same instant again: resend its setpoint
            return
        self.try_decide()

    # ---------------------------------------------------------------- deciding
    def try_decide(self) -> None:
        """Decide at the forecast's instant once the vehicle state of that instant is in."""
        f = self.forecast
        if f is None or (self.last is not None and f.t_s <= self.last[0] + 0.5 * self.dt):
            return
        states_in = all(s is not None and s.t_s >= f.t_s - TOL for s in (self.odom, self.battery, self.genset))
        # the plan beyond the forecast comes from the profile of the same instant, if profiles come at all
        pv, stream_timeout_s = self.profile, self.dt * self.sup_params.forecast_timeout_periods
        profile_in = pv is None or pv.t_s >= f.t_s - TOL or f.t_s - pv.t_s > stream_timeout_s + TOL
        if states_in and profile_in:
            self.decide(f.t_s)

    def watchdog(self) -> None:
        now = self.get_clock().now().nanoseconds * 1e-9
        if self.odom is not None:
            now = max(now, self.odom.t_s)
        started = self.last is not None or any(s is not None for s in (self.odom, self.battery, self.genset))
        if not started or (self.last is not None and now < self.last[0] + self.dt - TOL):
            self.due_since = None
            return
        wall = time.monotonic()
        if self.due_since is None:
            self.due_since = wall
        wait = self.timing.input_wait_s if self.forecast is not None else self.timing.startup_wait_s
        if wall - self.due_since > wait:
            self.decide(now)

    def decide(self, t_s: float) -> None:
        states = (self.odom, self.battery, self.genset)
        state_t = None if any(s is None for s in states) else min(s.t_s for s in states if s is not None)
        f = self.forecast
        directive = self.supervisor.directive(t_s, state_t, None if f is None else f.t_s, self.forecast_error)
        p_req = np.zeros(0)
        if directive.mode in (Mode.HOLD, Mode.SAFE_IDLE):
            decision = self.supervisor.command_without_controller(directive, t_s)
            over = False
        else:
            decision, p_req = self.control(t_s, directive)
            decision, over = self.supervisor.accept(decision, t_s)
        soc = self.battery.soc if self.battery is not None else math.nan
        power = decision.p_gen_target_w
        if not math.isfinite(power):  # hold / safe idle: the power at the commanded point
            sp = decision.setpoint
            power = float(self.powertrain.genset.electric_power_w(sp.engine_speed_rpm, sp.generator_torque_nm))
        setpoint = convert.setpoint_msg(decision, t_s, power)
        self.last = (t_s, setpoint, convert.decision_msg(decision, t_s, soc, p_req, "" if f is None else f.predictor,
                                                         self.dt, over))
        self.due_since = None
        self.publish(self.set_pub, setpoint)
        self.publish(self.dec_pub, self.last[2])
        self.count(f"decisions.{decision.mode.name.lower()}")
        level = DiagnosticStatus.OK if decision.mode == Mode.MPC else DiagnosticStatus.WARN
        self.set_status(level, f"{decision.mode.name}" + (f": {decision.reason}" if decision.reason else ""))

    def control(self, t_s: float, directive: Directive) -> tuple[Decision, np.ndarray]:
        """MPC or rule on the current state (inputs fresh: the supervisor checked their age)."""
        assert self.odom is not None and self.battery is not None and self.genset is not None
        vehicle, n = self.powertrain.params.vehicle, self.mpc_params.horizon_steps
        v_now = self.odom.v_mps
        p_bus = None if self.battery.p_batt_w is None else self.battery.p_batt_w + self.genset.genset_power_w
        last_step = self.previous is not None and abs(t_s - self.previous[0] - self.dt) <= TOL
        if last_step and self.previous is not None and p_bus is not None:
            # the bus power of the step that just ended (= demand + friction braking) gives the road
            self.road = estimate_road(p_bus, self.previous[1], v_now, self.dt, self.odom.yaw_rate_radps, vehicle,
                                      self.road)
        travelled = step_distance_m(self.previous[1], v_now, self.dt) if last_step and self.previous else 0.0
        self.previous = (t_s, v_now)
        plan, preview = None, None
        timeout_s = self.dt * self.sup_params.forecast_timeout_periods
        pv = self.profile
        if pv is not None and abs(pv.t_s - t_s) <= timeout_s + TOL:
            plan = planned_speeds_mps(pv.profile, t_s - pv.t_s, self.dt, n)
        if pv is not None and abs(pv.t_s - t_s) <= TOL:  # the road ahead, by arc length from the vehicle
            before = self.used_profile
            if before is None or not last_step or abs(before.t_s + self.dt - t_s) > TOL:
                before = None
            preview = road_preview(pv.road, None if before is None else before.road, travelled)
            self.used_profile = pv
        if directive.mode == Mode.MPC and self.forecast is not None:
            speeds = forecast_horizon_mps(self.forecast.v_mps, directive.forecast_age_steps, n, plan)
            p_req = demand_forecast_w(v_now, speeds, self.dt, self.road, vehicle, preview, 0.0)
            inputs = EmsInputs(t_s, self.battery.soc, self.genset.engine_speed_rpm, p_req)
            decision = self.mpc.decide(inputs, self.dt)
            if directive.reason and not decision.reason:
                decision = replace(decision, reason=directive.reason)
            return decision, p_req
        if plan is not None:
            p_req = demand_forecast_w(v_now, plan[:1], self.dt, self.road, vehicle, preview, 0.0)
        else:  # no plan either: this step's demand as the last one's
            p_req = np.array([p_bus if p_bus is not None else 0.0])
        decision = self.rule.decide(EmsInputs(t_s, self.battery.soc, self.genset.engine_speed_rpm, p_req), self.dt)
        return replace(decision, reason=directive.reason), p_req

    def diagnostic_values(self) -> dict[str, object]:
        ages = {f"{name}_stamp_s": "none" if s is None else s.t_s for name, s in
                (("odom", self.odom), ("battery", self.battery), ("genset", self.genset), ("forecast", self.forecast))}
        return {**ages, "last_decision_stamp_s": self.last[0] if self.last else "none",
                "last_solve_time_s": self.last[2].solve_time_s if self.last else "none",
                "road_resistance_coefficient": self.road.resistance_coefficient}


def main(args: list[str] | None = None) -> int:
    return run_node(EmsNode, args)


if __name__ == "__main__":
    sys.exit(main())
