# Stock OMPL RRT* with straight-line motions, optimising path length.
name: rrtstar
planner: og.RRTstar
objective: path_length
description: OMPL RRT*, Euclidean (path length) objective
params:
  range: 0.0              # 0: OMPL picks from the space extent
  goal_bias: 0.05
