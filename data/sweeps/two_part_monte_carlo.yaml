# A 200-run Monte-Carlo of the 2-part assembly with what the scenario can vary today: every run
# its own seed (LQR-RRT* sampling, smoothing), a start 1 cm off per axis (the robot knows where it
# is), and the carried part's true mass +-20 % (plant and controller both know it). The plant vs
# controller model errors, state noise and impulses need issue 10's faults: section:
# two_part_mismatch.yaml. docs/benchmarks.md ("Sweeps") has the results.
name: two_part_monte_carlo
description: 2-part assembly over 200 seeds, 1 cm start error, part mass +-20 % (NMPC, LQR-RRT* first solution)
kind: mission
base: pyramid_assembly
seed: 2
set:
  parts: 2
  controller.realtime.guard: false   # the iteration caps without the wall-clock guard: the same flight on any load
  planner.time_per_leg: 30.0
  planner.options.params.stop_on_first: true
sample:
  count: 200
  seed: 3
  factors:
    initial_state_error: {normal: [0.0, 0.01], size: 3}
    payload_mass: {uniform: [0.8, 1.2]}
timeout_s: 900
