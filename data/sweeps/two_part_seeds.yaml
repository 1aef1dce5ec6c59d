# 20 seeds of the 2-part assembly (the first two parts of the paper's pyramid), NMPC tracking.
# LQR-RRT* stops at its first solution (stop_on_first), so a run's plan depends on its seed only,
# not on the machine's load; time_per_leg is then only a cap. docs/benchmarks.md times this sweep
# with 2 Ray workers against --serial: `ompl-lqr sweep two_part_seeds [--serial]`.
name: two_part_seeds
description: the 2-part assembly over 20 seeds (LQR-RRT* first solution, NMPC)
kind: mission
base: pyramid_assembly
seed: 1
repeat: 20
set:
  parts: 2
  controller.realtime.guard: false   # the iteration caps without the wall-clock guard: the same flight on any load
  planner.time_per_leg: 30.0
  planner.options.params.stop_on_first: true
timeout_s: 900
