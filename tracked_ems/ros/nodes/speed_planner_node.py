"""speed_planner: the local speed profile (paper eq. 1-3) ahead of the vehicle.

Subscribes /planning/local_path (+ its per-pose speed limits and grade on
/planning/local_path_speed_limits) and /vehicle/odom; publishes /planning/speed_profile.
Replans on odometry, at most ``rate_hz`` by odometry stamp, from the vehicle's arc length on
the path (its position projected), its speed and the acceleration the previous plan meant it
to have now (plan stitching, as sim.drivers replans). An end of the path inside the window is a
stop (the autonomy-stack convention); a first pose stamped later than now means the vehicle
stands there until then (the plan starts that much later, as sim.drivers plans a dwell).
Parameters: tracked_ems.planning.params.PlannerParams, 1:1 (config/speed_planner.yaml).
"""

from __future__ import annotations

import sys
import time

from diagnostic_msgs.msg import DiagnosticStatus
from nav_msgs.msg import Odometry, Path
from sensor_msgs.msg import PointCloud2

from tracked_ems.ems.plausibility import check_odometry
from tracked_ems.errors import InputError
from tracked_ems.model.params import V_MAX_MPS
from tracked_ems.planning.curvature import PathGeometry, arc_length_on_path_m, local_path_geometry
from tracked_ems.planning.local_planner import (
    LocalPlanner,
    braking_profile,
    delayed,
    grade_at_rad,
    past_path_end,
    stitched_acceleration_mps2,
)
from tracked_ems.planning.params import PlannerParams, load_planner_params
from tracked_ems.planning.speed_planner import SpeedProfile
from tracked_ems.ros import convert, topics
from tracked_ems.ros.node import GraphNode, run_node
from tracked_ems.ros.parameters import DataclassParameters
from tracked_ems_msgs.msg import SpeedProfile as SpeedProfileMsg


class SpeedPlannerNode(GraphNode):
    managed = True

    def __init__(self) -> None:
        super().__init__("speed_planner")

    def configure(self) -> None:
        self.params = self.parameters(PlannerParams, load_planner_params())
        self.path: convert.PathSample | None = None
        self.attributes: convert.PathAttributes | None = None
        self.geometry: PathGeometry | None = None
        self.planner: LocalPlanner | None = None
        self.previous: tuple[float, SpeedProfile, SpeedProfileMsg] | None = None  # (stamp, plan, message)
        self.s_near: float | None = None
        self.pub = self.publisher(topics.TOPIC_PROFILE)
        # created in this order so a path sent before an odometry sample is taken before it
        self.subscribe(PointCloud2, topics.TOPIC_SPEED_LIMITS, self.on_attributes, topics.QOS_LATCHED)
        self.subscribe(Path, topics.TOPIC_PATH, self.on_path, topics.QOS_LATCHED)
        self.subscribe(Odometry, topics.TOPIC_ODOM, self.on_odom, topics.QOS_STATE)
        self.set_status(DiagnosticStatus.WARN, "no local path yet")

    def apply_parameters(self, group: DataclassParameters[PlannerParams]) -> None:
        self.params, self.planner = group.value, None

    def on_attributes(self, msg: PointCloud2) -> None:
        self.attributes = convert.path_attributes_from_msg(msg)
        self.planner, self.geometry = None, None

    def on_path(self, msg: Path | convert.PathPoints) -> None:  # PathPoints: offline replay (replay.offline)
        path = convert.path_from_msg(msg)
        self.check_stamp(topics.TOPIC_PATH, path.t_s)
        self.path, self.geometry, self.planner, self.s_near = path, None, None, None
        self.count("paths")

    def _attributes(self) -> convert.PathAttributes | None:
        """The path's attributes if they belong to it (same stamp, one per pose)."""
        attributes, path = self.attributes, self.path
        if attributes is None or path is None or abs(attributes.t_s - path.t_s) > convert.STAMP_TOLERANCE_S:
            return None
        if attributes.size != path.x_m.size:
            self.warn("attributes", f"{attributes.size} path attributes for {path.x_m.size} poses: ignored")
            return None
        return attributes

    def _planner(self) -> tuple[PathGeometry, LocalPlanner]:
        """Geometry and planner of the current path (built once per path and attributes)."""
        if self.planner is None or self.geometry is None:
            assert self.path is not None
            attributes, params = self._attributes(), self.params
            s_m, kappa = (None, None) if attributes is None else (attributes.s_m, attributes.curvature_1pm)
            self.geometry = local_path_geometry(self.path.x_m, self.path.y_m, params.path_noise_m,
                                                params.min_segment_m, s_m, kappa)
            v_max = None if attributes is None or attributes.v_max_mps is None else self.geometry.per_point(
                attributes.v_max_mps, "v_max_mps")
            self.planner = LocalPlanner(self.geometry, params, v_max_mps=v_max)
        return self.geometry, self.planner

    def on_odom(self, msg: Odometry) -> None:
        odom = convert.odom_from_msg(msg)
        self.check_stamp(topics.TOPIC_ODOM, odom.t_s)
        check_odometry(odom.v_mps, odom.yaw_rate_radps, V_MAX_MPS)
        if self.previous is not None:
            last_t, _, last_msg = self.previous
            if abs(odom.t_s - last_t) <= convert.STAMP_TOLERANCE_S:
                self.publish(self.pub, last_msg)  # the same sample again: a late subscriber may need the plan
                return
            if odom.t_s < last_t:  # the stream re-anchored behind a refused outlier: plan afresh
                self.previous = None
            elif odom.t_s < last_t + 1.0 / self.params.rate_hz - convert.STAMP_TOLERANCE_S:
                return
        if self.path is None:
            self.warn("no path", "odometry but no local path yet: not planning")
            return
        if self.path.frame_id != msg.header.frame_id:
            self.warn("frames", f"odometry frame {msg.header.frame_id!r} != path frame {self.path.frame_id!r}")
        started = time.perf_counter()
        geometry, planner = self._planner()
        s_now = arc_length_on_path_m(odom.x_m, odom.y_m, geometry.x_m, geometry.y_m, geometry.s_m, self.s_near)
        params = self.params
        if past_path_end(geometry, s_now, params.min_segment_m):
            profile = braking_profile(odom.speed_mps, params.d_max_mps2, params.dt_s)
            out = convert.speed_profile_msg(profile, odom.t_s, self.path.frame_id, 0.0, 0.0, dt_s=params.dt_s)
            self.previous, self.s_near = (odom.t_s, profile, out), s_now
            self.publish(self.pub, out)
            self.count("past_end_braking")
            return
        a_now = 0.0
        if self.previous is not None and odom.speed_mps > 0.0:
            a_now = stitched_acceleration_mps2(self.previous[1], odom.t_s - self.previous[0], params.dt_s)
        try:
            profile = planner.plan_from(s_now, odom.speed_mps, a_now)
        except InputError as exc:
            self.warn("replan", f"plan from a = {a_now:.3f} m/s^2 failed ({exc}); replanning from a = 0")
            profile = planner.plan_from(s_now, odom.speed_mps, 0.0)
        if self.path.depart_t_s > odom.t_s + convert.STAMP_TOLERANCE_S:
            profile = delayed(profile, self.path.depart_t_s - odom.t_s)
        attributes = self._attributes()
        grade = None if attributes is None or attributes.grade_rad is None else grade_at_rad(
            geometry, attributes.grade_rad, profile.s_m)
        out = convert.speed_profile_msg(profile, odom.t_s, self.path.frame_id, s_now - geometry.s_m[0],
                                        time.perf_counter() - started, grade)
        self.previous, self.s_near = (odom.t_s, profile, out), s_now
        self.publish(self.pub, out)
        self.count("plans")
        self.set_status(DiagnosticStatus.OK if profile.initial_speed_feasible else DiagnosticStatus.WARN,
                        profile.message or "planning")

    def diagnostic_values(self) -> dict[str, object]:
        last = self.previous
        return {"last_plan_stamp_s": last[0] if last else "none", "path_poses": 0 if self.path is None else
                self.path.x_m.size, "last_solve_time_s": last[2].solve_time_s if last else "none"}


def main(args: list[str] | None = None) -> int:
    return run_node(SpeedPlannerNode, args)


if __name__ == "__main__":
    sys.exit(main())
