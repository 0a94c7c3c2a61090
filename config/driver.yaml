# How the vehicle actually drives a scenario (tracked_ems/sim/motion.py), independent of the EMS:
# the motion controller tracks the planned speed with lag and limits; terrain, slopes, obstacles and
# tracking noise make the actual speed differ from the plan. All random parts come from one seed.
driver:
  substeps: 5                        # controller integration steps per sample step
  tracking_time_constant_s: 1.2      # first-order lag of the speed loop
  feedforward_gain: 0.6              # share of the planned acceleration applied as feed-forward
  integral_gain_per_s2: 0.15         # integral action on the speed error (removes steady slope/terrain error)
  integral_limit_mps2: 1.0           # anti-windup bound of the integral term
  accel_max_mps2: 1.5                # motion-controller acceleration limit (the vehicle's traction limit also applies)
  decel_max_mps2: 2.5                # motion-controller deceleration limit
  disturbance_gain: 0.4              # share of the terrain/slope force not in the feed-forward (pitch sensor covers the rest)
  terrain_resistance_variation: 0.2  # relative std of the rolling-resistance coefficient along the path
  terrain_correlation_m: 40.0        # typical length of a terrain patch
  accel_noise_mps2: 0.08             # std of the tracking noise (position-correlated)
  accel_noise_correlation_m: 15.0
  obstacle_rate_per_km: 0.5          # random obstacles the autonomy stack slows down for (not in the plan)
  obstacle_speed_min_mps: 1.5        # speed cap while passing an obstacle: uniform in [min, max]
  obstacle_speed_max_mps: 4.5
  obstacle_length_min_m: 5.0         # length of the slow zone: uniform in [min, max]
  obstacle_length_max_m: 25.0
  obstacle_decel_mps2: 1.2           # deceleration towards an obstacle's speed cap
  stop_tolerance_m: 1.5              # a stop counts as reached within this distance at stop_speed_mps
  stop_speed_mps: 0.3
