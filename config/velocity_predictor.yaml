# Velocity predictor node and the predictors of tracked_ems/prediction (paper §II.B, §IV.A).
velocity_predictor:
  ros__parameters:
    predictor: cnn_lstm        # exponential | markov | mlp | planned | cnn_lstm | persistence
    history_steps: 10          # H_h: past samples of actual speed (current one included)
    horizon_steps: 5           # H_p: forecast at t+dt ... t+H_p*dt (paper: 5 s); = speed_planner horizon_steps
    dt_s: 1.0                  # = speed_planner dt_s
    v_min_mps: 0.0             # eq. 18 lower bound
    v_max_mps: 8.0             # eq. 18 upper bound; = speed_planner v_max_mps (the vehicle's top speed)
    exponential_theta: 0.05    # index model decay per step (paper Table II: theta = 0.05)
    weights_dir: ""            # trained markov/mlp/cnn_lstm files; "" = shipped in tracked_ems/data/predictors
