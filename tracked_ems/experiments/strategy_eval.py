"""Score every strategy on a scenario against the global-DP optimum, exactly (paper Table III and beyond).

Exact basis: for each run, global DP is re-solved to end at that run's own final SOC, so
the gap needs no assumption about the value of charge:
    gap_to_dp_exact_pct = 100 (fuel - fuel_DP(SOC_final)) / fuel_DP(SOC_final)
    gap_closed_pct      = 100 (excess_rule - excess) / excess_rule,  excess = fuel - fuel_DP(SOC_final)
``fuel_equiv_g`` (fuel + lambda (SOC_initial - SOC_final)) and ``improvement_vs_rule_pct`` on it are
reported too, as the paper does, with lambda = ``charge_value_g_per_soc``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import Any

from tracked_ems.ems.controller import plan_horizon_steps
from tracked_ems.ems.mpc import MpcParams, load_mpc_params
from tracked_ems.model.powertrain import Powertrain
from tracked_ems.sim.closed_loop import RunResult
from tracked_ems.sim.drivers import Drive, drive_scenario
from tracked_ems.sim.scenario import Scenario
from tracked_ems.sim.strategies import ORACLE, run_ecms, run_global_dp, run_mpc, run_rule

EVALUATED_PREDICTORS = ("exponential", "markov", "mlp", "planned", "cnn_lstm", "persistence")
ROUTE_PREDICTORS = ("cnn_lstm", ORACLE)  # mpc_route_<predictor>: the route charge plan's terminal cost
SOC_CACHE_DECIMALS = 6


@dataclass
class ScenarioScore:
    name: str
    drive: Drive
    runs: dict[str, RunResult]
    dp_fuel_at_soc: dict[float, float]

    def table(self) -> dict[str, dict[str, Any]]:
        """Per strategy: the reported figures (JSON ``scenarios.<stem>.strategies``)."""
        rule = self.runs["rule"]
        rule_excess = rule.fuel_g - self.dp_fuel_at_soc[_key(rule.soc_final)]
        rule_equiv = float(rule.summary()["fuel_equiv_g"])  # type: ignore[arg-type]
        out: dict[str, dict[str, Any]] = {}
        for name, run in self.runs.items():
            summary = run.summary()
            dp_fuel = self.dp_fuel_at_soc[_key(run.soc_final)]
            excess = run.fuel_g - dp_fuel
            equiv = float(summary["fuel_equiv_g"])  # type: ignore[arg-type]
            out[name] = {
                "fuel_g": run.fuel_g,
                "fuel_equiv_g": equiv,
                "soc_final": run.soc_final,
                "soc_min": summary["soc_min"],
                "soc_max": summary["soc_max"],
                "improvement_vs_rule_pct": 100.0 * (rule_equiv - equiv) / rule_equiv,
                "dp_exact_fuel_g": dp_fuel,
                "gap_to_dp_exact_pct": 100.0 * excess / dp_fuel,
                "gap_closed_pct": 100.0 * (rule_excess - excess) / rule_excess if rule_excess > 0 else float("nan"),
                "modes": summary["modes"],
                "solve_time_p99_s": summary["solve_time_p99_s"],
                **{k: v for k, v in run.extra.items()
                   if k in ("equivalence_factor", "horizon_steps", "predictor", "cost", "charge_plans")},
            }
        return out


def _key(soc: float) -> float:
    return round(soc, SOC_CACHE_DECIMALS)


def score_scenario(scenario: Scenario, powertrain: Powertrain, seed: int = 0,
                   predictors: Sequence[str] = EVALUATED_PREDICTORS, mpc_params: MpcParams | None = None,
                   progress: Callable[[str], None] | None = None, plan_steps: int = 0,
                   route_predictors: Sequence[str] = ROUTE_PREDICTORS) -> ScenarioScore:
    """Drive once, run every strategy on the drive, re-solve global DP at each run's final SOC.

    ``plan_steps``: plan length to keep in the drive if more than the MPC needs (a horizon sweep);
    longer plans do not change how the vehicle moves.
    """
    given = mpc_params if mpc_params is not None else load_mpc_params()
    params = replace(given, cost="terminal") if given.cost == "route" else given  # mpc_<predictor>: as before
    steps = max(plan_horizon_steps(mpc_horizon_steps=params.horizon_steps), plan_steps)
    drive = drive_scenario(scenario, horizon_steps=steps, seed=seed)
    say = progress if progress is not None else (lambda _message: None)
    runs: dict[str, RunResult] = {}
    say("rule")
    runs["rule"] = run_rule(drive, powertrain)
    say("ecms")
    runs["ecms"] = run_ecms(drive, powertrain)
    for predictor in (*predictors, ORACLE):
        say(f"mpc_{predictor}")
        runs[f"mpc_{predictor}"] = run_mpc(drive, powertrain, predictor, params)
    if drive.route is not None:
        for predictor in route_predictors:
            say(f"mpc_route_{predictor}")
            runs[f"mpc_route_{predictor}"] = run_mpc(drive, powertrain, predictor, replace(params, cost="route"))
    say("global_dp")
    runs["global_dp"] = run_global_dp(drive, powertrain)
    dp_fuel: dict[float, float] = {}
    for name, run in runs.items():
        key = _key(run.soc_final)
        if key not in dp_fuel:
            say(f"exact DP for {name} (SOC_final {run.soc_final:.5f})")
            dp_fuel[key] = exact_dp_fuel_g(drive, powertrain, run.soc_final)
    return ScenarioScore(drive.name, drive, runs, dp_fuel)


def exact_dp_fuel_g(drive: Drive, powertrain: Powertrain, soc_final: float) -> float:
    """Fuel of the global-DP run (through the plant) that ends at ``soc_final``. The run lands within
    ~1e-4 of that SOC; that residual is removed with lambda (a bias below 0.01 % of fuel)."""
    lim = powertrain.params.limits
    target = min(max(soc_final, lim.soc_min), lim.soc_max)
    run = run_global_dp(drive, powertrain, target)
    return run.fuel_g - run.charge_value_g_per_soc * (run.soc_final - target)


def horizon_sweep(score: ScenarioScore, powertrain: Powertrain, horizons_steps: Sequence[int],
                  predictors: Sequence[str], progress: Callable[[str], None] | None = None,
                  ) -> dict[str, dict[int, dict[str, float]]]:
    """MPC at several horizons (predictor for its H_p steps, the plan beyond), scored exactly like the table.

    The score's drive must carry plans as long as the longest horizon (``score_scenario(plan_steps=...)``).
    """
    say = progress if progress is not None else (lambda _message: None)
    base = replace(load_mpc_params(), cost="terminal")  # the horizon's own worth, without the route
    drive = score.drive
    rule = score.runs["rule"]
    rule_excess = rule.fuel_g - score.dp_fuel_at_soc[_key(rule.soc_final)]
    out: dict[str, dict[int, dict[str, float]]] = {}
    for predictor in predictors:
        out[predictor] = {}
        for horizon in horizons_steps:
            say(f"sweep mpc_{predictor} at {horizon} steps")
            run = run_mpc(drive, powertrain, predictor, replace(base, horizon_steps=horizon))
            key = _key(run.soc_final)
            if key not in score.dp_fuel_at_soc:
                score.dp_fuel_at_soc[key] = exact_dp_fuel_g(drive, powertrain, run.soc_final)
            excess = run.fuel_g - score.dp_fuel_at_soc[key]
            summary = run.summary()
            out[predictor][horizon] = {
                "fuel_g": run.fuel_g,
                "soc_final": run.soc_final,
                "gap_to_dp_exact_pct": 100.0 * excess / score.dp_fuel_at_soc[key],
                "gap_closed_pct": 100.0 * (rule_excess - excess) / rule_excess if rule_excess > 0 else float("nan"),
                "solve_time_p50_s": float(summary["solve_time_p50_s"]),  # type: ignore[arg-type]
            }
    return out
