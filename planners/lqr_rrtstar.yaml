# LQR-RRT* (ours, the paper's planner): LQR metric, LQR steering, LQR cost.
name: lqr_rrtstar
planner: LQRRRTstar
objective: lqr
description: LQR-RRT* with the LQR cost-to-go metric and closed-loop LQR steering (the paper)
params:
  goal_bias: 0.1          # probability of sampling the goal
  gamma: null             # near radius constant in the LQR metric; null -> k-nearest rule
  k_nearest: null         # fixed k; null -> k = ceil(e (1 + 1/n_x) log n)
  max_near: 30
  max_candidates: 8
  attitude_band: 0.3      # rad: sampled attitude within this of the start/goal attitudes (null: bounds)
  sample_rates: false     # false: sampled targets at rest (equilibria the LQR steer can reach)
  connect_goal: true      # try a direct steer to the goal from every new node
  verify_nonlinear: true  # fly every reported solution on the nonlinear model; drop colliding ones
  interpolated_attitude: 0.5  # with a turn > attitude_band: this share of samples near the start->goal attitude interpolated at their progress
  max_attitude_step: 0.4  # rad: an extension turns at most this much (linear edge model; fewer rejected flights)
space:                    # LQRSpace settings this configuration plans with (table: docs/planning.md)
  dt: 0.2                 # s, RK4 step and LQR discretisation
  steer_steps: 15         # step budget of one extension
  metric: attitude_grid   # sample | attitude_grid | goal: where the LQR metric is linearised
  attitude_bin: 0.25      # rad, attitude_grid cell size
  steer_model: linear     # linear (batched closed loop, hot path) | nonlinear (clipped RK4 rollout)
  # Q, R: diagonal weights (lists) or omitted for the problem's defaults
