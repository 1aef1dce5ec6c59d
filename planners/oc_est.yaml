# OMPL's kinodynamic EST (ompl.control) on the same model and problem as oc_rrt.
name: oc_est
planner: oc.EST
objective: path_length
description: OMPL control EST, the robot base model as state propagator
params: {}              # OMPL 2.0.1 binds no setters for it (goal bias, range: C++ defaults)
