# Plant-simulator node (tracked_ems/ros/nodes/plant_sim_node.py): the vehicle on a scenario, in lockstep
# with the graph on sim time. Maps 1:1 to tracked_ems.ros.parameters.PlantSimParams. The vehicle,
# driver and planner settings come from vehicle.yaml, driver.yaml and speed_planner.yaml.
plant_sim:
  ros__parameters:
    scenario: default          # scenario CSV or a bundled name (default = proving_ground)
    seed: 0                    # seed of the drive's disturbances (same as `tracked-ems simulate --seed`)
    laps: 1                    # laps of a closed path
    dt_s: 1.0                  # plant / control step (= the EMS control period)
    horizon_steps: 0           # plan steps of the driver (a speed trace's plan): 0 = as `tracked-ems simulate`,
                               #   max(velocity_predictor horizon_steps, ems mpc.horizon_steps)
    rate: 10.0                 # sim-time speed-up over wall time; 0 = as fast as the lockstep allows
    duration_s: 0.0            # stop after this much sim time; 0 = at the end of the scenario
    follow_planner: true       # the vehicle follows /planning/speed_profile (false: the driver's own plan)
    step_timeout_s: 2.0        # wall time to wait for a step's setpoint, then step with the last one (counted)
    startup_wait_s: 60.0       # the same for the first step (discovery, model loading)
    profile_wait_s: 0.5        # wall time to wait for a step's profile once its setpoint is in
    republish_s: 0.5           # re-send a step's inputs this often while waiting (late joiners)
    path_ahead_m: 300.0        # local path ahead of the vehicle; > speed_planner window_m + path_republish_m
    path_behind_m: 10.0
    path_republish_m: 50.0     # a new local path after driving this far (or when the next stop changes)
    frame_id: map
    output_dir: ""             # summary.json and trace.csv at the end; "" = none
    diagnostics_period_s: 1.0
