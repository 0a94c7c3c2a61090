# How the vehicle actually drives a scenario (tracked_ems/sim/motion.py), independent of the EMS:
# the motion controller tracks the planned speed with lag and limits; terrain, slopes, obstacles and
# tracking noise make the actual speed differ from the plan. All random parts come from one seed.
# Units, ranges and meaning: `tracked-ems params --markdown` (declared on DriverParams).
driver:
  substeps: 5
  tracking_time_constant_s: 1.2
  feedforward_gain: 0.6
  integral_gain_per_s2: 0.15
  integral_limit_mps2: 1.0
  accel_max_mps2: 1.5
  decel_max_mps2: 2.5
  disturbance_gain: 0.4              # the pitch sensor covers the rest
  terrain_resistance_variation: 0.2
  terrain_correlation_m: 40.0
  accel_noise_mps2: 0.08
  accel_noise_correlation_m: 15.0
  obstacle_rate_per_km: 0.5
  obstacle_speed_min_mps: 1.5
  obstacle_speed_max_mps: 4.5
  obstacle_length_min_m: 5.0
  obstacle_length_max_m: 25.0
  obstacle_decel_mps2: 1.2
  stop_tolerance_m: 1.5
  stop_speed_mps: 0.3
