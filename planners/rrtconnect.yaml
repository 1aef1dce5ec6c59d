name: rrtconnect
planner: og.RRTConnect
objective: path_length
description: OMPL RRT-Connect (feasibility only, first solution)
params:
  range: 0.0
