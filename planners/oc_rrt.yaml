# OMPL's kinodynamic RRT (ompl.control): random controls held 1-15 steps of dt, propagated on the
# planner's model (the locked-arm rigid body, RK4), same validity checker and goal region as the
# geometric planners (ompl_lqr/planning/kinodynamic.py).
name: oc_rrt
planner: oc.RRT
objective: path_length    # not optimised (a control RRT stops at its first solution); Benchmark needs one
description: OMPL control RRT, the robot base model as state propagator
params:
  goal_bias: 0.05
  intermediate_states: false
