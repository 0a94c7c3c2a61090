"""A vehicle stack written for the tests, not plant_sim: what an autonomy stack beside the EMS does.

On wall-clock time it publishes a real path (a TUM race-track centre line from ../shared/data,
once, transient-local), odometry at 20 Hz (with covariance, child frame, z = 0.4 m), battery at
2 Hz and genset state at 10 Hz, each on the topic named on the command line, and applies the
setpoints it receives to its own simple plant: the engine follows the commanded speed at its
rate limit, the generator the commanded torque; the battery carries the rest of the track
demand (eq. 13 of the project's model). Its driver accelerates to a cruise speed along the path;
``--reverse-at T``: stopped at T, 8 s of reversing from T (back up at 1.5 m/s, stop), then a 2 s
pivot turn at zero speed, then on. At the end it writes every setpoint it received (and when) as JSON.

    python vehicle_client.py --duration 120 --out result.json [--prefix /stack] [--reverse-at 50]
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import numpy as np
import rclpy
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry
from nav_msgs.msg import Path as PathMsg
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import BatteryState

from tracked_ems.model.powertrain import load_powertrain
from tracked_ems.model.vehicle import demand_power_w, motor_limited_bus_power_w
from tracked_ems_msgs.msg import GensetSetpoint, GensetState

SHARED_PATH = Path(__file__).resolve().parents[3] / "shared" / "data" / "paths" / "tumftm_brandshatch_centerline.csv"
TICK_S = 0.05  # odometry at 20 Hz
CRUISE_MPS, ACCEL_MPS2, REVERSE_MPS = 6.0, 0.5, -1.5
REVERSE_S, PIVOT_S, PIVOT_RADPS = 8.0, 2.0, 0.3


def target_speed(t: float, reverse_at: float | None) -> tuple[float, float]:
    """(speed, pivot yaw rate) the driver wants at ``t`` s: cruise; or, around ``reverse_at``, stop
    (from 6 s before), back up for REVERSE_S (the last 2 s stopping again), then the pivot turn."""
    if reverse_at is not None:
        r = t - reverse_at
        if -6.0 <= r < 0.0 or REVERSE_S - 2.0 <= r < REVERSE_S:
            return 0.0, 0.0
        if 0.0 <= r < REVERSE_S - 2.0:
            return REVERSE_MPS, 0.0
        if REVERSE_S <= r < REVERSE_S + PIVOT_S:
            return 0.0, PIVOT_RADPS
    return CRUISE_MPS, 0.0


class VehicleClient:
    def __init__(self, args: argparse.Namespace) -> None:
        self.args = args
        self.node = rclpy.create_node("vehicle_stack")
        self.pt = load_powertrain()
        xy = np.loadtxt(SHARED_PATH, delimiter=",", skiprows=1, usecols=(0, 1))
        self.x, self.y = xy[:, 0], xy[:, 1]
        self.s = np.concatenate(([0.0], np.cumsum(np.hypot(np.diff(self.x), np.diff(self.y)))))
        heading = np.unwrap(np.arctan2(np.gradient(self.y), np.gradient(self.x)))
        self.heading = heading
        self.kappa = np.gradient(heading) / np.maximum(np.gradient(self.s), 1e-6)
        lim = self.pt.params.limits
        self.pos_m, self.v, self.yaw_extra = 0.0, 0.0, 0.0
        self.soc, self.speed_rpm, self.torque_nm = 0.6, lim.engine_speed_min_rpm, 0.0
        self.command: tuple[float, float] | None = None
        self.received: list[dict[str, object]] = []
        latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        state = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        p = args.prefix
        self.path_pub = self.node.create_publisher(PathMsg, args.path_topic or f"{p}/planning/local_path", latched)
        self.odom_pub = self.node.create_publisher(Odometry, f"{p}/vehicle/odom" if p else "/vehicle/odom", state)
        self.batt_pub = self.node.create_publisher(BatteryState, f"{p}/vehicle/battery" if p else "/vehicle/battery",
                                                   state)
        self.gen_pub = self.node.create_publisher(GensetState, f"{p}/vehicle/genset_state" if p else
                                                  "/vehicle/genset_state", state)
        self.node.create_subscription(GensetSetpoint, f"{p}/ems/genset_setpoint" if p else "/ems/genset_setpoint",
                                      self.on_setpoint, state)
        self.ticks = 0
        self.t0 = time.monotonic()
        self.publish_path()
        self.node.create_timer(TICK_S, self.tick)

    def now_msg(self):  # noqa: ANN201 - a builtin_interfaces Time
        return self.node.get_clock().now().to_msg()

    def publish_path(self) -> None:
        msg = PathMsg()
        msg.header.stamp, msg.header.frame_id = self.now_msg(), "map"
        for x, y, h in zip(self.x, self.y, self.heading, strict=True):
            pose = PoseStamped()
            pose.header = msg.header
            pose.pose.position.x, pose.pose.position.y, pose.pose.position.z = float(x), float(y), 0.4
            pose.pose.orientation.z, pose.pose.orientation.w = math.sin(h / 2), math.cos(h / 2)
            msg.poses.append(pose)
        self.path_pub.publish(msg)

    def on_setpoint(self, msg: GensetSetpoint) -> None:
        self.command = (float(msg.engine_speed_rpm), float(msg.generator_torque_nm))
        stamp = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
        self.received.append({"wall_s": time.monotonic() - self.t0, "t_s": stamp, "mode": int(msg.mode),
                              "reason": msg.mode_reason, "engine_speed_rpm": msg.engine_speed_rpm,
                              "generator_torque_nm": msg.generator_torque_nm, "genset_power_w": msg.genset_power_w})

    def tick(self) -> None:
        t = time.monotonic() - self.t0
        target, pivot = target_speed(t, self.args.reverse_at)
        dv = float(np.clip(target - self.v, -ACCEL_MPS2 * 2 * TICK_S, ACCEL_MPS2 * TICK_S))
        a = dv / TICK_S
        self.v += dv
        self.pos_m = float(np.clip(self.pos_m + self.v * TICK_S, 0.0, self.s[-1]))
        kappa = float(np.interp(self.pos_m, self.s, self.kappa))
        self.yaw_extra += pivot * TICK_S
        yaw_rate = self.v * kappa + pivot
        vp = self.pt.params.vehicle
        p_req = float(motor_limited_bus_power_w(demand_power_w(abs(self.v), a * np.sign(self.v or 1.0), 0.0,
                                                               yaw_rate, vp.rolling_resistance, vp), vp))
        lim, gen = self.pt.params.limits, self.pt.genset
        if self.command is not None:  # the plant follows the EMS: speed at its rate limit, torque as commanded
            step = lim.engine_speed_rate_max_rpm_per_s * TICK_S
            self.speed_rpm += float(np.clip(self.command[0] - self.speed_rpm, -step, step))
            self.torque_nm = min(self.command[1], float(gen.shaft_torque_max_nm(self.speed_rpm)))
        p_gen = float(gen.electric_power_w(self.speed_rpm, self.torque_nm))
        p_batt = p_req - p_gen
        battery = self.pt.battery
        self.soc = float(battery.soc_next(self.soc, p_batt, TICK_S))
        stamp = self.now_msg()
        x = float(np.interp(self.pos_m, self.s, self.x))
        y = float(np.interp(self.pos_m, self.s, self.y))
        yaw = float(np.interp(self.pos_m, self.s, self.heading)) + self.yaw_extra
        odom = Odometry()
        odom.header.stamp, odom.header.frame_id, odom.child_frame_id = stamp, "map", "base_link"
        odom.pose.pose.position.x, odom.pose.pose.position.y, odom.pose.pose.position.z = x, y, 0.4
        odom.pose.pose.orientation.z, odom.pose.pose.orientation.w = math.sin(yaw / 2), math.cos(yaw / 2)
        odom.pose.covariance = [0.01 if i % 7 == 0 else 0.0 for i in range(36)]
        odom.twist.twist.linear.x, odom.twist.twist.angular.z = self.v, yaw_rate
        odom.twist.covariance = [0.001 if i % 7 == 0 else 0.0 for i in range(36)]
        self.odom_pub.publish(odom)
        if self.ticks % 2 == 0:
            g = GensetState()
            g.header.stamp = stamp
            g.engine_speed_rpm, g.generator_torque_nm, g.engine_torque_nm = self.speed_rpm, self.torque_nm, \
                self.torque_nm
            g.fuel_rate_gps = float(gen.fuel_rate_gps(self.speed_rpm, self.torque_nm))
            g.genset_power_w = p_gen
            self.gen_pub.publish(g)
        if self.ticks % 10 == 0:
            b = BatteryState()
            b.header.stamp = stamp
            b.percentage = self.soc
            b.voltage = float(battery.terminal_voltage_v(self.soc, p_batt))
            b.current = -p_batt / b.voltage
            b.present = True
            self.batt_pub.publish(b)
        self.ticks += 1


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--duration", type=float, default=120.0)
    parser.add_argument("--out", required=True)
    parser.add_argument("--prefix", default="", help="every topic under this prefix (a stack's own names)")
    parser.add_argument("--path-topic", default="")
    parser.add_argument("--reverse-at", type=float, default=None)
    args = parser.parse_args()
    rclpy.init()
    client = VehicleClient(args)
    try:
        while time.monotonic() - client.t0 < args.duration:
            rclpy.spin_once(client.node, timeout_sec=0.01)
    finally:
        Path(args.out).write_text(json.dumps({"setpoints": client.received, "ticks": client.ticks}))
        client.node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
