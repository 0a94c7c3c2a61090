"""Plausibility of the vehicle's readings: finite values no vehicle of this model can produce are
malformed input, refused like NaN (the node warns and keeps the last good reading); they are never
used by the EMS.

The bounds come from the model with a generous margin (``margin``), so that a real sensor's noise,
a tracked vehicle's pivot turn or reversing is never refused, but 1e300 rpm, 500 km/h or an SOC
that jumps by a third in a second is:

- engine speed within [0, engine_margin x engine_speed_max_rpm] (a governed engine overshoots its
  maximum by a few percent at most); genset power within
  [-margin x power_max, margin x power_max] (a slowing shaft may feed the generator briefly);
- speed magnitude <= SPEED_MARGIN x v_max (reversing is valid: the sign is the direction), yaw rate
  magnitude <= YAW_RATE_MAX_RADPS (a pivot turn stays well below one turn per second);
- battery power within margin x its limits; an SOC step from the last accepted reading no larger
  than what the battery's power limit moves in that time, times the margin, plus ``soc_jump_allowed``
  (a BMS re-estimating its SOC). When a reading is refused for a step, ``reanchor_after`` readings
  in a row that agree with each other are taken as the battery's new SOC (a real re-calibration).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from tracked_ems.errors import InputError
from tracked_ems.model.powertrain import Powertrain

SPEED_MARGIN = 1.5  # odometry faster than this times the vehicle's top speed is no reading
YAW_RATE_MAX_RADPS = 2.0 * math.pi  # a pivot turn stays well below one turn per second


@dataclass(frozen=True)
class PlausibilityLimits:
    engine_speed_max_rpm: float
    genset_power_max_w: float
    v_max_mps: float
    battery_power_max_w: float
    soc_rate_max_per_s: float
    soc_jump_allowed: float = 0.02
    reanchor_after: int = 3

    @classmethod
    def from_powertrain(cls, powertrain: Powertrain, v_max_mps: float, margin: float = 1.5,
                        engine_margin: float = 1.1) -> PlausibilityLimits:
        """Bounds from the model: ``margin`` times each physical limit (``engine_margin`` for the speed)."""
        if not (margin >= 1.0 and engine_margin >= 1.0 and v_max_mps > 0.0):
            raise InputError(f"plausibility: need margin >= 1 and v_max_mps > 0, got {margin}, {v_max_mps}")
        params, battery = powertrain.params, powertrain.battery
        p_batt_max = max(params.battery.p_discharge_max_w, params.battery.p_charge_max_w)
        voc_min = float(battery.voc_v(params.battery.soc_hard_min))
        soc_rate = p_batt_max / (voc_min * battery.capacity_as)  # I = P / V at the lowest OCV
        return cls(engine_speed_max_rpm=engine_margin * params.limits.engine_speed_max_rpm,
                   genset_power_max_w=margin * powertrain.genset.power_max_w,
                   v_max_mps=v_max_mps, battery_power_max_w=margin * p_batt_max, soc_rate_max_per_s=margin * soc_rate)


def _bounded(value: float, lo: float, hi: float, what: str) -> None:
    if not (math.isfinite(value) and lo <= value <= hi):
        raise InputError(f"{what} {value:.6g} is implausible (outside [{lo:.6g}, {hi:.6g}])")


def check_genset(engine_speed_rpm: float, genset_power_w: float, limits: PlausibilityLimits) -> None:
    _bounded(engine_speed_rpm, 0.0, limits.engine_speed_max_rpm, "genset_state.engine_speed_rpm")
    _bounded(genset_power_w, -limits.genset_power_max_w, limits.genset_power_max_w, "genset_state.genset_power_w")


def check_odometry(v_mps: float, yaw_rate_radps: float, v_max_mps: float) -> None:
    """Speed (either sign: reversing is valid) within SPEED_MARGIN x the top speed ``v_max_mps``, yaw rate
    within YAW_RATE_MAX_RADPS."""
    v_limit = SPEED_MARGIN * v_max_mps
    _bounded(v_mps, -v_limit, v_limit, "odom.twist.linear.x (speed)")
    _bounded(yaw_rate_radps, -YAW_RATE_MAX_RADPS, YAW_RATE_MAX_RADPS, "odom.twist.angular.z (yaw rate)")


class SocTracker:
    """Accepts battery readings whose SOC steps are physical (see the module docstring)."""

    def __init__(self, limits: PlausibilityLimits) -> None:
        self.limits = limits
        self.last: tuple[float, float] | None = None  # (stamp, SOC) of the last accepted reading
        self._refused: list[tuple[float, float]] = []

    def max_step(self, elapsed_s: float) -> float:
        return self.limits.soc_rate_max_per_s * max(elapsed_s, 0.0) + self.limits.soc_jump_allowed

    def check(self, t_s: float, soc: float, p_batt_w: float | None) -> None:
        """Accept the reading (it becomes the reference) or raise InputError naming why."""
        if p_batt_w is not None:
            _bounded(p_batt_w, -self.limits.battery_power_max_w, self.limits.battery_power_max_w,
                     "battery power (voltage x current)")
        if self.last is not None:
            t_last, soc_last = self.last
            step = self.max_step(abs(t_s - t_last))
            if abs(soc - soc_last) > step:
                if self._agrees(t_s, soc):
                    self._accept(t_s, soc)
                    return
                raise InputError(f"battery SOC {soc:.4f} is implausible: {abs(soc - soc_last):.4f} from "
                                 f"{soc_last:.4f} in {abs(t_s - t_last):.3f} s (at most {step:.4f})")
        self._accept(t_s, soc)

    def _agrees(self, t_s: float, soc: float) -> bool:
        """A refused reading: with the ones refused just before it, is it the battery's new SOC?"""
        if self._refused:
            t_prev, soc_prev = self._refused[-1]
            if abs(soc - soc_prev) > self.max_step(abs(t_s - t_prev)):
                self._refused = []
        self._refused.append((t_s, soc))
        return len(self._refused) >= self.limits.reanchor_after

    def _accept(self, t_s: float, soc: float) -> None:
        self.last, self._refused = (t_s, soc), []
