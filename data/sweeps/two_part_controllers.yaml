# The 2-part assembly flown by each tracking controller, 10 seeds each, with LQR-RRT* (first
# solution) and RRT-Connect as the planners: which pair places both parts, how close it flies,
# how long each control step takes (the report's solve-time CDF is per controller).
name: two_part_controllers
description: 2-part assembly, NMPC / LTV-MPC / LQR x LQR-RRT* (first solution) / RRT-Connect, 10 seeds each
kind: mission
base: pyramid_assembly
seed: 7
repeat: 10
set:
  parts: 2
  planner.time_per_leg: 30.0
grid:
  controller: [nmpc, ltv-mpc, lqr]
  planner:
    - {case: lqr_rrtstar_first, set: {planner: lqr_rrtstar, planner.options.params.stop_on_first: true}}
    - rrtconnect
timeout_s: 900
