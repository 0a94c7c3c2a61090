"""The vehicle on its mission route as the energy planner sees it, from the vehicle's own signals.

The energy planner runs beside the EMS, not inside it, so it keeps its own estimates from the same
inputs: the arc length on the route from the odometry's position (``planning.route.route_arc_length_m``:
nearest point around the last one, monotone, the lap kept), and the slow mean of the ground's rolling
coefficient (``ems.forecast.GroundResistance``) from eq. (13) inverted over each pair of consecutive
control steps (``estimate_road`` on the bus power of the step that just ended), less the route's grade
just driven, as :class:`~tracked_ems.ems.controller.EmsController` keeps its own.

``observe`` returns the :class:`~tracked_ems.ems.charge_plan.RouteState` of the instant with the
estimate as it was before that instant's step is folded in: what the offline loop hands the planner
(the controller's estimate before it steps).
"""

from __future__ import annotations

import math

import numpy as np

from tracked_ems.ems.charge_plan import RouteState
from tracked_ems.ems.controller import STAMP_TOLERANCE_S
from tracked_ems.ems.forecast import GroundResistance, RoadEstimate, estimate_road
from tracked_ems.errors import InputError
from tracked_ems.model.params import VehicleParams
from tracked_ems.planning.route import Route, route_arc_length_m


class RouteTracker:
    """Arc length on the route and ground-resistance mean from odometry, SOC and bus power."""

    def __init__(self, vehicle: VehicleParams, dt_s: float) -> None:
        if not dt_s > 0.0:
            raise InputError(f"route tracker: dt_s must be > 0, got {dt_s}")
        self.vehicle, self.dt_s = vehicle, dt_s
        self.road = RoadEstimate(vehicle.rolling_resistance, 0.0)
        self.ground = GroundResistance(vehicle.rolling_resistance)
        self._previous: tuple[float, float] | None = None  # (stamp, speed) of the last observation
        self._route_id: str | None = None
        self.s_m: float | None = None  # the last arc length on the current route

    def observe(self, route: Route, t_s: float, x_m: float, y_m: float, v_mps: float, yaw_rate_radps: float,
                soc: float, p_batt_w: float | None, p_gen_w: float, t_route_s: float = 0.0) -> RouteState:
        """The vehicle on ``route`` at ``t_s`` (speed magnitude ``v_mps``; ``p_batt_w`` and ``p_gen_w`` the
        battery (None when unknown) and genset power over the step just ended; ``t_route_s`` the time since
        a trace route's start). A new route id starts the search for the vehicle over the whole route."""
        if not all(math.isfinite(v) for v in (t_s, v_mps, yaw_rate_radps, soc, t_route_s)):
            raise InputError("route tracker: stamp, speed, yaw rate, SOC and route time must be finite")
        if route.route_id != self._route_id:
            self._route_id, self.s_m = route.route_id, None
        s_m = route_arc_length_m(route, x_m, y_m, self.s_m)
        state = RouteState(t_s, s_m, v_mps, soc, self.ground.value, t_route_s)
        previous, dt = self._previous, self.dt_s
        p_bus_w = None if p_batt_w is None else p_batt_w + p_gen_w  # demand + friction braking
        if previous is not None and p_bus_w is not None and abs(t_s - previous[0] - dt) <= STAMP_TOLERANCE_S:
            estimate = estimate_road(p_bus_w, previous[1], v_mps, dt, yaw_rate_radps, self.vehicle, self.road)
            if estimate is not self.road:  # observable (moving, no friction braking)
                self.road = estimate
                grade = float(np.interp(s_m - 0.5 * v_mps * dt, route.s_m, route.grade_rad))
                self.ground.update(estimate.resistance_coefficient, grade, dt)
        self._previous, self.s_m = (t_s, v_mps), s_m
        return state
