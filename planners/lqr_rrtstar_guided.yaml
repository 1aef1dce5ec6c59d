# LQR-RRT* guided through narrow spaces: the paper's planner (lqr_rrtstar) plus corridor guidance
# (ompl_lqr/planning/guide.py, docs/planning.md "Narrow spaces"): a quick geometric corridor is
# found and centred, the tree is seeded with a chain of rest-to-rest LQR steers along it, and half
# of the samples are drawn near it. Everything else as lqr_rrtstar.
name: lqr_rrtstar_guided
planner: LQRRRTstar
objective: lqr
description: LQR-RRT* seeded and sampled along a centred geometric corridor (narrow passages)
params:
  goal_bias: 0.1
  gamma: null
  k_nearest: null
  max_near: 30
  max_candidates: 8
  attitude_band: 0.3
  sample_rates: false
  connect_goal: true
  verify_nonlinear: true
  interpolated_attitude: 0.5
  max_attitude_step: 0.4
  corridor_seed: true       # seed the tree with rest-to-rest LQR steers along the centred corridor
  corridor_bias: 0.5        # share of samples drawn near the corridor
  corridor_step: 0.25       # m: waypoint spacing
  corridor_spread: null     # m: sample spread; null -> half the local clearance
  corridor_iterations: 4000 # RRT-Connect iterations of the corridor search
space:
  dt: 0.2
  steer_steps: 15
  metric: attitude_grid
  attitude_bin: 0.25
  steer_model: linear
