# LQR-RRT* with kinodynamic (fixed-final-state, free final time) LQR steering: Webb & van den
# Berg's Kinodynamic RRT* steer on the linear model about each attitude cell
# (ompl_lqr/planning/fixed_time_steer.py, docs/planning.md "Kinodynamic variant"). Targets are
# sampled with velocities, every edge reaches its target exactly (on the linear model) at the
# cheapest horizon whose inputs and states stay inside the limits and bounds, and the cost is the
# linear model's LQR cost about the goal (what the benchmark's flown cost measures), so the tree
# optimises fast trajectories that carry the start's momentum. Everything else as lqr_rrtstar.
name: lqr_rrtstar_kinodynamic
planner: LQRRRTstar
objective: lqr
description: LQR-RRT* with fixed-final-state LQR steering to moving targets (Kinodynamic RRT*)
params:
  goal_bias: 0.1
  gamma: null
  k_nearest: null
  max_near: 30
  max_candidates: 8
  attitude_band: 0.3
  sample_rates: true        # targets with velocities: a fixed-final-state steer reaches them
  connect_goal: true
  verify_nonlinear: true    # fly every reported solution on the nonlinear model (tracking the plan)
  interpolated_attitude: 0.5
  max_attitude_step: 0.4
space:
  dt: 0.2
  steer_steps: 15           # an extension keeps at most this many steps of its steer
  connect_steps: 100        # the longest horizon (20 s): connections, and the extension's steer
  metric: attitude_grid
  attitude_bin: 0.25
  steer_model: fixed_time
