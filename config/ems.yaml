# Parameters of the ems node (ROS 2 parameter file). Each section maps 1:1 to a core dataclass:
# rule -> tracked_ems.ems.rule.RuleParams. Nested keys become dotted ROS parameters (rule.soc_gain_w).
ems:
  ros__parameters:
    rule:
      soc_gain_w: 600000.0   # power-following rule: W of extra genset power per unit SOC below target
    dp_grid:
      speed_points: 12       # engine speed grid over [engine_speed_min_rpm, engine_speed_max_rpm]
      power_points: 41       # genset electric power levels over [0, genset_power_max_w]
    mpc:
      horizon_steps: 5       # the paper's 5 s (CNN-LSTM); longer (e.g. 20) uses the planned profile beyond its 5 s
      cost: terminal         # terminal (fuel + value of stored charge) | eq4 (paper's eq. 4)
      soc_points: 21         # local SOC grid over what the horizon can reach
      charge_value_g_per_soc: 0.0   # 0 = derive from the genset's best average efficiency
      soc_pull_g_per_soc2: 20000.0   # terminal: soft quadratic pull to soc_target (equilibrium offset ~ dlambda / 2 pull)
      charge_value_gain_g_per_soc2_s: 0.0   # terminal: lambda += gain (soc_target - SOC) dt each decision
      w_fuel: 1.0            # eq4: omega_1
      w_soc_per_s: 2000.0    # eq4: omega_2 per second
      report_plan: true      # roll the optimum out over the horizon for /ems/decision (offline loop: off)
    supervisor:               # tracked_ems.ems.supervisor.SupervisorParams: the EMS fallbacks
      control_period_s: 1.0               # one decision per period (= the plant / MPC step dt)
      forecast_timeout_periods: 2.0       # forecast older than this (or malformed): power-following rule
      state_timeout_periods: 2.0          # odometry / battery / genset older than this: hold the last safe setpoint
      hold_periods: 3.0                   # then ramp to safe idle
      idle_torque_ramp_nm_per_s: 50.0     # safe idle: generator torque ramp-down
      solve_budget_s: 0.25                # MPC solve slower than this: flagged best effort
    node:                     # tracked_ems.ros.parameters.NodeTiming: the ems node's waits (wall clock)
      input_wait_s: 0.3                   # wait this long for the period's forecast, then decide without it
      startup_wait_s: 30.0                # the same before the first forecast (discovery, model loading)
      diagnostics_period_s: 1.0
