# Plant-simulator node: the vehicle on a scenario, in lockstep with the graph on sim time. The
# vehicle, driver and planner settings come from vehicle.yaml, driver.yaml and speed_planner.yaml.
# Units, ranges and meaning: `tracked-ems params --markdown` (declared on PlantSimParams).
plant_sim:
  ros__parameters:
    scenario: default          # default = proving_ground
    seed: 0
    laps: 1
    dt_s: 1.0                  # = ems supervisor.control_period_s
    horizon_steps: 0
    rate: 10.0
    duration_s: 0.0
    follow_planner: true
    step_timeout_s: 2.0
    startup_wait_s: 60.0
    profile_wait_s: 0.5
    republish_s: 0.5
    path_ahead_m: 300.0
    path_behind_m: 10.0
    path_republish_m: 50.0
    frame_id: map
    output_dir: ""
    diagnostics_period_s: 1.0
    setpoint_source_node: ems
