# What the EMS decided in one control period, and why: for bags, replay and operators.
# Topic: /ems/decision (EMS -> bags, ops), one per /ems/genset_setpoint.
#
# header.stamp: the control instant t0 (same stamp as the setpoint it explains).
# Horizon: N steps of dt_s; step k covers [t0 + k*dt_s, t0 + (k+1)*dt_s).
# Per-step arrays (engine_speed_plan_rpm, generator_torque_plan_nm, genset_power_plan_w,
# p_req_forecast_w) have N values; soc_plan has N + 1 values (soc_plan[0] = soc_now,
# soc_plan[k+1] = SOC at the end of step k). All arrays are empty in the rule modes.
std_msgs/Header header

# Same values as the GensetSetpoint.MODE_* constants.
uint8 MODE_MPC=0
uint8 MODE_FALLBACK_RULE=1
uint8 MODE_BEST_EFFORT=2
uint8 MODE_HOLD=3
uint8 MODE_SAFE_IDLE=4
uint8 MODE_RULE=5
uint8 MODE_ECMS=6
uint8 MODE_GLOBAL_DP=7

uint8 mode
string mode_reason

# predictor whose forecast was used (VelocityForecast.predictor), empty if none
string predictor

# horizon step [s]
float64 dt_s
# wall time spent solving [s]
float64 solve_time_s
# true when the solve hit its time budget (mode is then MODE_BEST_EFFORT)
bool over_budget

# optimal cost over the horizon and its terms: fuel [g] and the SOC (terminal/deviation)
# penalty in fuel-equivalent grams; cost_total = cost_fuel_g + cost_soc
float64 cost_total
float64 cost_fuel_g
float64 cost_soc

# battery state of charge at t0, fraction 0..1
float64 soc_now
# planned SOC trajectory, fraction 0..1, N + 1 values
float64[] soc_plan
# planned controls over the horizon, N values each
float64[] engine_speed_plan_rpm
float64[] generator_torque_plan_nm
float64[] genset_power_plan_w
# DC-bus power demand forecast the plan was made for [W] (eq. 13), N values
float64[] p_req_forecast_w
