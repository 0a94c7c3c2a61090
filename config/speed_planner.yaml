# Local speed planner (paper section II.A, eq. 1-3): the speed_planner node's parameters.
# Units, ranges and meaning: `tracked-ems params --markdown` (declared on PlannerParams).
# v_max_mps is not set here: the vehicle's top speed (model.params.V_MAX_MPS) is its default,
# shared with velocity_predictor's eq. 18 bound.
speed_planner:
  ros__parameters:
    a_lat_max_mps2: 2.0
    a_max_mps2: 1.0
    d_max_mps2: 1.5
    j_max_mps3: 1.0
    jerk_limit: true
    v_min_curve_mps: 0.5
    window_m: 200.0
    grid_spacing_m: 1.0
    dt_s: 1.0
    horizon_steps: 5          # = velocity_predictor horizon_steps
    tolerance_mps: 1.0e-6
    max_iterations: 500
    rate_hz: 10.0
    path_noise_m: 0.05
    min_segment_m: 0.01
