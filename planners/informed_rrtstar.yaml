name: informed_rrtstar
planner: og.InformedRRTstar
objective: lqr
description: OMPL Informed RRT* with the LQR motion cost (heuristic 0, so informed sampling cannot prune)
params:
  range: 0.0
  goal_bias: 0.05
