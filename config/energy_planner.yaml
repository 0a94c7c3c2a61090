# The energy_planner node's parameters (the route charge plan, tracked_ems.ems.charge_plan).
# Units, ranges and meaning: `tracked-ems params --markdown`.
energy_planner:
  ros__parameters:
    charge_plan:
      stage_s: 5.0
      soc_points: 101
      power_points: 41
      horizon_max_s: 3600.0
      replan_period_s: 30.0
      valid_s: 90.0
      position_tolerance_m: 50.0
      speed_tolerance_mps: 3.0
      terminal_penalty_g_per_soc: 200000.0
    node:
      input_wait_s: 0.3
      startup_wait_s: 30.0
      diagnostics_period_s: 1.0
