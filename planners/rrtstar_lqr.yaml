# Stock OMPL RRT* optimising the LQR cost (straight-line motions, LQR motion cost).
name: rrtstar_lqr
planner: og.RRTstar
objective: lqr
description: OMPL RRT* with the LQR cost-to-go as motion cost
params:
  range: 0.0
  goal_bias: 0.05
