# Predicted vehicle speed over the EMS horizon.
# Topic: /ems/velocity_forecast (predictor -> EMS), 1 Hz.
#
# header.stamp: the forecast origin t0 (time of the last speed sample used).
# Step k (k = 0 .. N-1) covers [t0 + k*dt_s, t0 + (k+1)*dt_s); v_mps[k] is the
# predicted speed at the end of step k, t0 + (k+1)*dt_s. v_now_mps is the speed at t0.
std_msgs/Header header

# Name of the predictor that made it: exponential, markov, mlp, planned, cnn_lstm, ...
string predictor

# step length of the horizon [s], > 0
float64 dt_s

# speed at the forecast origin t0 [m/s]
float64 v_now_mps

# predicted speed [m/s], N values, >= 0
float64[] v_mps

# speed planned for the same instants by the speed planner [m/s] (N values, or empty
# when no speed profile was available); the predictor's input and the EMS's reference.
float64[] v_plan_mps

# false: do not use this forecast (reason in invalid_reason); the EMS falls back.
bool valid
string invalid_reason
