# Where does the 2-part assembly stop succeeding? two_part_mismatch.yaml's model errors, state noise
# and impulses all scaled by `severity` (1 = +-20 % mass and inertia, 1 cm / 1 deg noise, impulses
# N(0, 0.05 N s) per axis every 20 s), 20 runs per level; the noise is "sampled" from a one-value
# choice so that severity scales it too. The report's "Where success drops below 95 %" reads the
# answer off the severity column. The planner runs issue 10's iteration budget per leg.
name: two_part_mismatch_severity
description: two_part_mismatch at severities 0.25, 0.5, 0.75 (20 runs each)
kind: mission
base: pyramid_assembly
seed: 6
seed_fields: [faults.seed]
set:
  parts: 2
  controller.realtime.guard: false   # the iteration caps without the wall-clock guard: the same flight on any load
  faults.impulse.every: 20.0
  faults.impulse.first: 10.0
grid:
  severity: [0.25, 0.5, 0.75]              # 1.0 is two_part_mismatch (200 runs)
sample:
  count: 20
  seed: 5
  factors:
    mass_error: {uniform: [-0.2, 0.2]}
    inertia_error: {uniform: [-0.2, 0.2]}
    impulse: {normal: [0.0, 0.05], size: 3}
    position_noise: {choice: [0.01]}            # m, x severity
    attitude_noise: {choice: [0.01745]}         # rad (1 deg), x severity
timeout_s: 900
