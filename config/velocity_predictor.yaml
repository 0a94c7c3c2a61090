# Velocity predictor node and the predictors (paper section II.B, IV.A).
# Units, ranges and meaning: `tracked-ems params --markdown` (declared on PredictorParams, NodeTiming).
# v_max_mps is not set here: the vehicle's top speed (model.params.V_MAX_MPS), as the planner's.
velocity_predictor:
  ros__parameters:
    predictor: cnn_lstm
    history_steps: 10
    horizon_steps: 5           # = speed_planner horizon_steps
    dt_s: 1.0                  # = speed_planner dt_s
    v_min_mps: 0.0
    exponential_theta: 0.05    # paper Table II
    weights_dir: ""            # "" = shipped in tracked_ems/data/predictors
    node:
      input_wait_s: 0.3
      startup_wait_s: 30.0
      diagnostics_period_s: 1.0
