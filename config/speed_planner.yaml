# Local speed planner (tracked_ems/planning, paper section II.A, eq. 1-3); the speed_planner
# node's ROS parameters map 1:1 to tracked_ems.planning.params.PlannerParams.
speed_planner:
  ros__parameters:
    v_max_mps: 8.0            # global speed limit (eq. 1)
    a_lat_max_mps2: 2.0       # lateral acceleration limit (eq. 1)
    a_max_mps2: 1.0           # longitudinal acceleration limit (eq. 2)
    d_max_mps2: 1.5           # longitudinal deceleration limit, positive magnitude (eq. 2)
    j_max_mps3: 1.0           # jerk limit (eq. 3)
    jerk_limit: true          # false: time-optimal forward-backward profile (eq. 1-2 only)
    v_min_curve_mps: 0.5      # curve speed floor (v_max still caps it)
    window_m: 200.0           # planning window ahead of the vehicle
    grid_spacing_m: 1.0       # local planning grid: longer path segments are subdivided
    dt_s: 1.0                 # sample time of the planned speed sequence
    horizon_steps: 5          # planned speed sequence length (paper: 5 s horizon at 1 s)
    tolerance_mps: 1.0e-6     # fixpoint tolerance on the speed change per iteration
    max_iterations: 500       # iteration cap
    rate_hz: 10.0             # replanning rate of the node
    path_noise_m: 0.05        # path point noise (std) the curvature smoothing assumes
    min_segment_m: 0.01       # path points closer than this are merged
