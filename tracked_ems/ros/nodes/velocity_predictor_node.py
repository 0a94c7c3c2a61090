"""velocity_predictor: the speed forecast over the EMS horizon, once per sample period (1 Hz).

Subscribes /vehicle/odom (the speed history: one sample per ``dt_s`` of odometry time) and
/planning/speed_profile; publishes /ems/velocity_forecast. The forecast for a sample is made
when the profile planned from that sample (or a later one) has arrived, or after
``node.input_wait_s`` of wall time with the latest profile; a predictor that needs the plan
and has none publishes an invalid forecast (the EMS falls back). Parameters:
tracked_ems.prediction.params.PredictorParams 1:1 (config/velocity_predictor.yaml), plus node.*.
"""

from __future__ import annotations

import sys
import time
from collections import deque
from typing import Any

import numpy as np
from diagnostic_msgs.msg import DiagnosticStatus
from nav_msgs.msg import Odometry

from tracked_ems.ems.plausibility import check_odometry
from tracked_ems.model.params import V_MAX_MPS
from tracked_ems.planning.resample import planned_speeds_mps
from tracked_ems.prediction.base import Predictor
from tracked_ems.prediction.params import PredictorParams, load_predictor_params
from tracked_ems.prediction.registry import load_predictor
from tracked_ems.ros import convert, topics
from tracked_ems.ros.node import WATCHDOG_PERIOD_S, GraphNode, run_node
from tracked_ems.ros.parameters import (
    DataclassParameters,
    NodeTiming,
    load_node_timing,
)
from tracked_ems_msgs.msg import SpeedProfile, VelocityForecast


class VelocityPredictorNode(GraphNode):
    managed = True

    def __init__(self) -> None:
        super().__init__("velocity_predictor")

    def configure(self) -> None:
        self.params = self.parameters(PredictorParams, load_predictor_params())
        self.timing = self.parameters(NodeTiming, load_node_timing("velocity_predictor"), prefix="node.")
        self.predictor: Predictor = self._load()
        self.history: deque[tuple[float, float]] = deque(maxlen=self.params.history_steps)
        self.profile: convert.ProfileSample | None = None
        self.pending: tuple[float, float] | None = None  # (sample stamp, wall time) still to forecast
        self.last: tuple[float, VelocityForecast] | None = None
        self.profile_seen = False
        self.predict_time_s = 0.0
        self.pub = self.publisher(topics.TOPIC_FORECAST)
        self.subscribe(Odometry, topics.TOPIC_ODOM, self.on_odom, topics.QOS_STATE)
        self.subscribe(SpeedProfile, topics.TOPIC_PROFILE, self.on_profile, topics.QOS_COMMAND)
        self.wall_timer(WATCHDOG_PERIOD_S, self.watchdog)
        self.set_status(DiagnosticStatus.WARN, "no odometry yet")
        self.log.info(f"predictor {self.predictor.name}: H_h {self.params.history_steps}, H_p "
                      f"{self.params.horizon_steps}, dt {self.params.dt_s} s")

    def _load(self) -> Predictor:
        return load_predictor(self.params.predictor, self.params)  # cnn_lstm runs in numpy: no torch

    def apply_parameters(self, group: DataclassParameters[Any]) -> None:
        if group.cls is PredictorParams:
            self.params = group.value
            self.predictor = self._load()
            self.history = deque(self.history, maxlen=self.params.history_steps)
        else:
            self.timing = group.value

    def on_odom(self, msg: Odometry) -> None:
        odom = convert.odom_from_msg(msg)
        self.check_stamp(topics.TOPIC_ODOM, odom.t_s)
        check_odometry(odom.v_mps, odom.yaw_rate_radps, V_MAX_MPS)
        tolerance_s = convert.STAMP_TOLERANCE_S
        if self.history:
            last_t = self.history[-1][0]
            if odom.t_s < last_t - tolerance_s:  # the stream re-anchored behind a refused outlier
                self.history.clear()
            elif odom.t_s < last_t + self.params.dt_s - tolerance_s:
                if self.last is not None and abs(self.last[0] - odom.t_s) <= tolerance_s:
                    self.publish(self.pub, self.last[1])  # the same sample again: resend its forecast
                return
        self.history.append((odom.t_s, odom.speed_mps))
        self.pending = (odom.t_s, time.monotonic())
        self.try_forecast()

    def on_profile(self, msg: SpeedProfile) -> None:
        sample = convert.speed_profile_from_msg(msg)
        self.check_stamp(topics.TOPIC_PROFILE, sample.t_s)
        self.profile, self.profile_seen = sample, True
        self.try_forecast()

    def watchdog(self) -> None:
        if self.pending is not None:
            wait = self.timing.input_wait_s if self.profile_seen else self.timing.startup_wait_s
            if time.monotonic() - self.pending[1] > wait:
                self.try_forecast(force=True)

    def try_forecast(self, force: bool = False) -> None:
        if self.pending is None:
            return
        t_sample, params, profile = self.pending[0], self.params, self.profile
        fresh = profile is not None and profile.t_s >= t_sample - convert.STAMP_TOLERANCE_S
        if not fresh and not force:
            return
        plan = None if profile is None else planned_speeds_mps(profile.profile, t_sample - profile.t_s, params.dt_s,
                                                               params.horizon_steps)
        speeds = np.array([v_mps for _, v_mps in self.history])
        name, v_now = self.predictor.name, float(speeds[-1])
        if plan is None and self.predictor.uses_plan:
            empty = convert.ForecastSample(t_sample, name, params.dt_s, v_now, np.zeros(0), np.zeros(0))
            out = convert.forecast_msg(empty, valid=False, invalid_reason="no speed profile")
            self.warn("no plan", f"{name} needs the speed profile and none arrived")
        else:
            started = time.perf_counter()
            forecast = self.predictor.predict(speeds, plan)
            self.predict_time_s = time.perf_counter() - started
            out = convert.forecast_msg(convert.ForecastSample(t_sample, name, params.dt_s, v_now, forecast,
                                                              np.zeros(0) if plan is None else plan))
            if not fresh:
                self.count("forecasts_without_fresh_profile")
        self.pending, self.last = None, (t_sample, out)
        self.publish(self.pub, out)
        self.count("forecasts")
        self.set_status(DiagnosticStatus.OK if fresh else DiagnosticStatus.WARN,
                        "forecasting" if fresh else "speed profile stale")

    def diagnostic_values(self) -> dict[str, object]:
        return {"predictor": self.predictor.name, "history_samples": len(self.history),
                "last_forecast_stamp_s": self.last[0] if self.last else "none",
                "last_predict_time_s": self.predict_time_s}


def main(args: list[str] | None = None) -> int:
    return run_node(VelocityPredictorNode, args)


if __name__ == "__main__":
    sys.exit(main())
