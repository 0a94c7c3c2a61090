"""plant_sim: the series-hybrid vehicle on a scenario, in lockstep with the graph, on sim time.

Per control step k (stamp t_k) it publishes /clock, /vehicle/odom, /vehicle/battery and
/vehicle/genset_state (and a new /planning/local_path with its speed limits and grade when
the path changes: sim.drive.PathDriver.local_path, to the next stop; during a dwell to the stop
after it, its first pose stamped with the departure time), then waits for the
/ems/genset_setpoint stamped t_k and the /planning/speed_profile stamped t_k, steps the
scenario's driver (sim.drive: the vehicle follows the profile's speeds) and the plant
(sim.plant), and publishes step k+1 no earlier than ``dt_s / rate`` of wall time after step k.
A setpoint missing for ``step_timeout_s`` is replaced by the last one (counted); a missing
profile by the driver's own plan (counted); inputs are re-sent every ``republish_s`` while
waiting. A speed-trace scenario publishes its own plan as the speed profile. At the end (or
``duration_s``) it writes summary.json / trace.csv to ``output_dir`` and exits 0.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np
from diagnostic_msgs.msg import DiagnosticStatus
from nav_msgs.msg import Odometry
from nav_msgs.msg import Path as PathMsg
from rclpy.duration import Duration
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import BatteryState, PointCloud2

from tracked_ems.cli.graph_report import charge_value_of_config, run_summary, write_run
from tracked_ems.ems.controller import plan_horizon_steps
from tracked_ems.ems.strategy import Mode
from tracked_ems.errors import InputError
from tracked_ems.model.genset import GensetSetpoint
from tracked_ems.model.powertrain import load_powertrain
from tracked_ems.planning.resample import planned_speeds_mps
from tracked_ems.ros import convert, topics
from tracked_ems.ros.node import GraphNode, run_node
from tracked_ems.ros.parameters import PLANT_SIM_SPECS, PlantSimParams, load_plant_sim_params
from tracked_ems.sim.closed_loop import RunResult
from tracked_ems.sim.drive import LocalPath, PathDriver, TraceDriver
from tracked_ems.sim.plant import Plant, Road, StepRecord
from tracked_ems.sim.scenario import PathScenario, load_scenario
from tracked_ems_msgs.msg import GensetSetpoint as SetpointMsg
from tracked_ems_msgs.msg import GensetState, SpeedProfile

TOL = convert.STAMP_TOLERANCE_S
ACK_TIMEOUT_S = 1.0  # a new path must reach the planner before the odometry that needs it
PROGRESS_STEPS = 100  # an info line every this many steps


class PlantSimNode(GraphNode):
    def __init__(self) -> None:
        super().__init__("plant_sim")
        self.p = p = self.parameters(PlantSimParams, load_plant_sim_params(), PLANT_SIM_SPECS)
        scenario = load_scenario(p.scenario)
        self.scenario_name = scenario.name
        pt = self.powertrain = load_powertrain()
        self.horizon = p.horizon_steps or plan_horizon_steps()
        self.driver: PathDriver | TraceDriver
        if isinstance(scenario, PathScenario):
            self.driver = PathDriver(scenario, seed=p.seed, laps=p.laps, dt_s=p.dt_s, horizon_steps=self.horizon)
        else:
            self.driver = TraceDriver(scenario, seed=p.seed, dt_s=p.dt_s, horizon_steps=self.horizon)
        self.follow = p.follow_planner and isinstance(self.driver, PathDriver)
        self.plant = Plant(pt, p.dt_s)
        self.drive = self.driver.initial_state()
        self.state = self.plant.initial_state(None, v_mps=self.drive.v_mps)
        self.t0 = self.state.t_s
        self.setpoint = GensetSetpoint(pt.params.limits.engine_speed_min_rpm, 0.0)
        self.mode = Mode.SAFE_IDLE
        self.record: StepRecord | None = None
        self.records: list[StepRecord] = []
        self.modes: list[Mode] = []
        self.response_s: list[float] = []
        self.path: LocalPath | None = None
        self.path_sent_at_m = 0.0
        self.sp_now: tuple[convert.SetpointSample, float] | None = None
        self.profile_now: convert.ProfileSample | None = None
        self.sent_at = self.last_send = 0.0
        self.publish_at: float | None = None
        self.anchor: float | None = None  # wall time of step 0's advance: the schedule of the rate
        self.started_wall = time.monotonic()
        self.clock_pub = self.create_publisher(Clock, topics.TOPIC_CLOCK, topics.QOS_CLOCK)
        self.odom_pub = self.create_publisher(Odometry, topics.TOPIC_ODOM, topics.QOS_STATE)
        self.battery_pub = self.create_publisher(BatteryState, topics.TOPIC_BATTERY, topics.QOS_STATE)
        self.genset_pub = self.create_publisher(GensetState, topics.TOPIC_GENSET_STATE, topics.QOS_STATE)
        self.path_pub = self.create_publisher(PathMsg, topics.TOPIC_PATH, topics.QOS_LATCHED)
        self.limits_pub = self.create_publisher(PointCloud2, topics.TOPIC_SPEED_LIMITS, topics.QOS_LATCHED)
        self.profile_pub = None if isinstance(self.driver, PathDriver) else self.create_publisher(
            SpeedProfile, topics.TOPIC_PROFILE, topics.QOS_COMMAND)
        self.subscribe(SetpointMsg, topics.TOPIC_SETPOINT, self.on_setpoint, topics.QOS_COMMAND)
        if self.follow:
            self.subscribe(SpeedProfile, topics.TOPIC_PROFILE, self.on_profile, topics.QOS_COMMAND)
        self.timer = self.wall_timer(1.0, self.on_timer)
        self.timer.cancel()  # type: ignore[no-untyped-call]
        self.log.info(f"{scenario.name}: {type(self.driver).__name__}, dt {p.dt_s} s, rate x{p.rate or 'max'}")
        self.send_inputs(first=True)

    @property
    def t_s(self) -> float:
        return self.state.t_s

    # ---------------------------------------------------------------- inputs of the current step
    def send_inputs(self, first: bool = False) -> None:
        now = time.monotonic()
        if first:
            self.sent_at = now
            self.sp_now, self.profile_now = None, None
            self._send_path()
        t, d, rec = self.t_s, self.drive, self.record
        self.publish(self.clock_pub, convert.clock_msg(t))
        if isinstance(self.driver, PathDriver):
            x, y, yaw = self.driver.pose_at(d.s_m)
        else:
            x, y, yaw = d.s_m, 0.0, 0.0
            plan = np.concatenate(([d.v_mps], self.driver.plan_speeds_mps(d)))
            assert self.profile_pub is not None
            self.publish(self.profile_pub, convert.uniform_speed_profile_msg(plan, self.p.dt_s, t, self.p.frame_id))
        yaw_rate = rec.yaw_rate_radps if rec else 0.0
        self.publish(self.odom_pub, convert.odom_msg(t, x, y, yaw, d.v_mps, yaw_rate, self.p.frame_id, "base_link"))
        bat, p_batt = self.powertrain.battery, rec.p_batt_w if rec else 0.0
        voltage = float(bat.terminal_voltage_v(self.state.soc, p_batt))  # under the last step's load
        self.publish(self.battery_pub, convert.battery_msg(t, self.state.soc, voltage, p_batt, bat.params.capacity_ah))
        genset = convert.GensetSample(t, self.state.engine_speed_rpm, rec.engine_torque_nm if rec else 0.0,
                                      rec.generator_torque_nm if rec else 0.0, rec.fuel_rate_gps if rec else 0.0,
                                      rec.p_gen_w if rec else 0.0)
        self.publish(self.genset_pub, convert.genset_state_msg(genset))
        self.last_send = now
        self.poll()

    def _send_path(self) -> None:
        if not isinstance(self.driver, PathDriver):
            return
        p, d = self.p, self.drive
        path = self.driver.local_path(d, p.path_ahead_m, p.path_behind_m)
        old = self.path
        changed = (old is None or old.ends_at_stop != path.ends_at_stop
                   or (path.ends_at_stop and abs(old.s_end_m - path.s_end_m) > TOL)
                   or (not path.ends_at_stop and d.s_m - self.path_sent_at_m >= p.path_republish_m))
        if not changed:
            return
        self.path, self.path_sent_at_m = path, d.s_m
        attributes = convert.PathAttributes(self.t_s, path.s_m, path.curvature_1pm, path.v_max_mps, path.grade_rad)
        self.publish(self.limits_pub, convert.path_attributes_msg(attributes, p.frame_id))
        self.publish(self.path_pub, convert.path_msg(path.x_m, path.y_m, self.t_s, p.frame_id, self.t_s + path.wait_s))
        self.count("paths")
        # Reliable readers acknowledge: the planner holds the path before this step's odometry.
        for pub in (self.limits_pub, self.path_pub):
            if pub.get_subscription_count() and not pub.wait_for_all_acked(Duration(seconds=ACK_TIMEOUT_S)):
                self.warn("ack", f"{pub.topic_name} not acknowledged within {ACK_TIMEOUT_S} s")

    # ---------------------------------------------------------------- what comes back
    def on_setpoint(self, msg: SetpointMsg) -> None:
        sample = convert.setpoint_from_msg(msg)
        if abs(sample.t_s - self.t_s) <= TOL:
            if self.sp_now is None:
                self.sp_now = (sample, time.monotonic())
                self.poll()
        elif sample.t_s < self.t_s:
            self.count("late_setpoints")
        else:
            raise InputError(f"setpoint stamped {sample.t_s:.3f} s is ahead of the simulation ({self.t_s:.3f} s)")

    def on_profile(self, msg: SpeedProfile) -> None:
        sample = convert.speed_profile_from_msg(msg)
        if abs(sample.t_s - self.t_s) <= TOL and self.profile_now is None:
            self.profile_now = sample
            self.poll()

    def on_timer(self) -> None:
        self.timer.cancel()  # type: ignore[no-untyped-call]
        self.poll()

    def arm(self, at: float) -> None:
        self.timer.timer_period_ns = int(max(at - time.monotonic(), 1e-4) * 1e9)
        self.timer.reset()  # type: ignore[no-untyped-call]

    # ---------------------------------------------------------------- stepping
    def poll(self) -> None:
        if self.finished:
            return
        now = time.monotonic()
        if self.publish_at is not None:  # the next step is computed and waits for its wall time
            if now < self.publish_at:
                return self.arm(self.publish_at)
            self.publish_at = None
            return self.send_inputs(first=True)
        p = self.p
        timeout = p.startup_wait_s if not self.records else p.step_timeout_s
        if self.sp_now is None:
            if now - self.sent_at <= timeout:
                if now - self.last_send >= p.republish_s:
                    return self.send_inputs()
                return self.arm(min(self.last_send + p.republish_s, self.sent_at + timeout))
            self.count("setpoint_timeouts")
            self.warn("timeout", f"no setpoint for t = {self.t_s:.1f} s within {timeout} s: holding the last one")
        elif self.follow and self.profile_now is None and now - self.sp_now[1] <= p.profile_wait_s:
            self.count("profile_waits")
            return self.arm(self.sp_now[1] + p.profile_wait_s)
        self.advance(now)

    def advance(self, now: float) -> None:
        p = self.p
        if self.sp_now is not None:
            sample, arrived = self.sp_now
            self.setpoint, self.mode = sample.setpoint, sample.mode
            self.response_s.append(arrived - self.sent_at)
        if self.follow and self.profile_now is not None:
            pv = self.profile_now
            plan = planned_speeds_mps(pv.profile, self.t_s - pv.t_s, p.dt_s, self.horizon)
        else:
            plan = self.driver.plan_speeds_mps(self.drive)
            self.count("own_plan_steps")
        self.drive = self.driver.step(self.drive, plan)
        d = self.drive
        road = Road(d.grade_rad, d.rolling_resistance, d.curvature_1pm)
        self.state, self.record = self.plant.step(self.state, road, d.v_mps, self.setpoint)
        self.records.append(self.record)
        self.modes.append(self.mode)
        if self.anchor is None:
            self.anchor = now
        if len(self.records) % PROGRESS_STEPS == 0:
            self.log.info(f"t = {self.t_s:.0f} s: SOC {self.state.soc:.4f}, fuel {self.state.fuel_g:.1f} g, "
                          f"{self.counters.get('setpoint_timeouts', 0)} setpoint timeouts")
        ended = d.done or (p.duration_s > 0.0 and self.t_s - self.t0 >= p.duration_s - TOL)
        if ended:
            return self.finish()
        due = self.anchor + (self.t_s - self.t0 - p.dt_s) / p.rate if p.rate > 0.0 else now
        self.publish_at = due
        self.set_status(DiagnosticStatus.OK if not self.counters.get("setpoint_timeouts") else DiagnosticStatus.WARN,
                        f"t = {self.t_s:.0f} s, SOC {self.state.soc:.4f}")
        self.poll()

    # ---------------------------------------------------------------- the end
    def finish(self) -> None:
        self.finished = True
        if not self.records:
            return
        result = RunResult(self.scenario_name, "mpc_graph", self.records, self.modes, [], self.state.soc,
                           time.monotonic() - self.started_wall, charge_value_of_config(self.powertrain))
        stepping_s = time.monotonic() - (self.anchor if self.anchor is not None else self.started_wall)
        counters = {k: v for k, v in self.counters.items() if not k.startswith("warnings.")}
        summary = run_summary(result, self.response_s, self.p.dt_s, self.p.rate, stepping_s,
                              {"seed": self.p.seed, **counters})
        self.log.info("summary " + json.dumps({k: summary[k] for k in (
            "fuel_g", "fuel_equiv_g", "soc_final", "steps", "setpoint_timeouts", "own_plan_steps", "modes")}))
        if self.p.output_dir:
            write_run(Path(self.p.output_dir), result, summary)
            self.log.info(f"wrote summary.json and trace.csv to {self.p.output_dir}")

    def diagnostic_values(self) -> dict[str, object]:
        return {"sim_time_s": self.t_s, "steps": len(self.records), "soc": self.state.soc,
                "fuel_g": self.state.fuel_g, "mode": self.mode.name}


def main(args: list[str] | None = None) -> int:
    return run_node(PlantSimNode, args)


if __name__ == "__main__":
    sys.exit(main())
