# Where does the 2-part assembly stop succeeding? two_part_mismatch.yaml's model errors and
# impulses scaled by `severity` (1 = +-20 % mass and inertia, 0.05 N s impulses), 40 runs per level;
# the report's "Where success drops below 95 %" reads the answer off the severity column.
# Needs issue 10's faults: section; the planner runs issue 10's iteration budget per leg.
name: two_part_mismatch_severity
description: two_part_mismatch at severities 0.5-4 (40 runs each)
kind: mission
base: pyramid_assembly
seed: 6
seed_fields: [faults.seed]
set:
  parts: 2
  position_noise: 0.01
  attitude_noise: 0.01745
  faults.impulse.every: 20.0
  faults.impulse.first: 10.0
grid:
  severity: [0.5, 1.0, 2.0, 3.0, 4.0]
sample:
  count: 40
  seed: 5
  factors:
    mass_error: {uniform: [-0.2, 0.2]}
    inertia_error: {uniform: [-0.2, 0.2]}
    impulse: {normal: [0.0, 0.05], size: 3}
timeout_s: 900
