# Speed profile planned along the local path from the vehicle's current position
# (paper eq. 1-3: curvature speed limit, acceleration/jerk-limited forward-backward pass).
# Topic: /planning/speed_profile (planner -> predictor, EMS).
#
# header.stamp: time of the odometry sample the plan starts from (t_s = 0 there).
# header.frame_id: frame of the local path the plan was computed on.
#
# All arrays have the same length N >= 2 and are index-aligned: sample i says the
# vehicle is planned to be s_m[i] along the path at t_s[i], moving at v_mps[i] and
# accelerating at a_mps2[i]. s_m and t_s are non-decreasing, s_m[0] = 0 and
# t_s[0] = 0 at the vehicle's current position.
# Sampling: dt_s > 0 means the samples are uniform in time (t_s[i] = i * dt_s);
# dt_s = 0 means they sit at the path's stations (uniform in s_m, not in time).
std_msgs/Header header

float64 dt_s

# arc length along the path from the vehicle's current position [m]
float64[] s_m
# planned speed [m/s], >= 0
float64[] v_mps
# planned longitudinal acceleration [m/s^2]
float64[] a_mps2
# planned time of arrival at s_m[i], relative to header.stamp [s]
float64[] t_s
# signed path curvature at s_m[i] [1/m], left turn positive (yaw rate = v * curvature)
float64[] curvature_1pm
# road grade at s_m[i] [rad], uphill positive; 0 where unknown
float64[] grade_rad

# Arc length of the vehicle's projection onto the path, from the path's first pose [m]
float64 s_offset_m
# Speed and acceleration the plan starts from (from odometry) [m/s], [m/s^2]
float64 v_now_mps
float64 a_now_mps2

# Planner status: converged = the forward-backward passes met their tolerance within
# the iteration limit; iterations = passes used; solve_time_s = wall time of the plan.
bool converged
uint32 iterations
float64 solve_time_s
