name: bitstar
planner: og.BITstar
objective: lqr
description: OMPL BIT* with the LQR motion cost
params:
  samples_per_batch: 100
