# OMPL's kinodynamic KPIECE1 (ompl.control) on the same model and problem as oc_rrt; it uses the
# state space's default projection (OMPL infers the cell sizes).
name: oc_kpiece1
planner: oc.KPIECE1
objective: path_length
description: OMPL control KPIECE1, the robot base model as state propagator
params: {}              # OMPL 2.0.1 binds no setters for it (goal bias, range: C++ defaults)
