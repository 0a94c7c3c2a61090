"""Power-following rule, the paper's baseline (§IV.B).

Rule: the genset's electric power target is this step's demand plus an SOC correction,
P_gen* = clip(P_req + k_soc (SOC_target - SOC), 0, P_gen,max), run on the genset's
fuel-optimal operating line (speed for that power, rate-limited; torque for the power at
the reachable speed). Regeneration is left to the battery.
"""

from __future__ import annotations

from dataclasses import dataclass

from tracked_ems.config import load_params
from tracked_ems.ems.strategy import Decision, EmsInputs, Mode
from tracked_ems.model.genset import Genset
from tracked_ems.params import check_ranges, param


@dataclass(frozen=True)
class RuleParams:
    """The power-following rule (``config/ems.yaml``, section ``rule``)."""

    soc_gain_w: float = param(600000.0, unit="W", lo=0.0,
                              description="extra genset power per unit SOC below target (0.1 SOC asks 60 kW)")

    def __post_init__(self) -> None:
        check_ranges(self, "rule")


def rule_power_target_w(p_req_w: float, soc: float, soc_target: float, gain_w: float, p_max_w: float) -> float:
    """Power following with SOC correction, clipped to the genset's range."""
    return min(max(p_req_w + gain_w * (soc_target - soc), 0.0), p_max_w)


class PowerFollowingRule:
    name = "rule"

    def __init__(self, genset: Genset, params: RuleParams | None = None) -> None:
        self.genset = genset
        self.params = params if params is not None else load_params(RuleParams, "ems", section="rule")

    def decide(self, inputs: EmsInputs, dt_s: float) -> Decision:
        p_req = float(inputs.p_req_forecast_w[0]) if inputs.p_req_forecast_w.size else 0.0
        target = rule_power_target_w(p_req, inputs.soc, self.genset.params.limits.soc_target,
                                     self.params.soc_gain_w, self.genset.power_max_w)
        setpoint = self.genset.setpoint_for_power(inputs.engine_speed_rpm, target, dt_s)
        return Decision(setpoint, Mode.RULE, target)
