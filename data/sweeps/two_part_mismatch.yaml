# The issue's Monte-Carlo: the 2-part assembly with the plant's masses and inertias +-20 % off the
# controller's model, 1 cm / 1 deg state-estimate noise and random impulse disturbances, 200 runs.
# Needs issue 10's faults: section (until it lands, the sweep refuses it naming the field); the
# planner runs issue 10's iteration budget per leg (reproducible on any load).
name: two_part_mismatch
description: 2-part assembly, plant vs controller mass and inertia +-20 %, 1 cm / 1 deg noise, random impulses
kind: mission
base: pyramid_assembly
seed: 4
seed_fields: [faults.seed]          # each run its own noise stream
set:
  parts: 2
  controller.realtime.guard: false   # the iteration caps without the wall-clock guard: the same flight on any load
  position_noise: 0.01              # m
  attitude_noise: 0.01745           # rad (1 deg)
  faults.impulse.every: 20.0        # an impulse every 20 s of mission time ...
  faults.impulse.first: 10.0        # ... from t = 10 s
sample:
  count: 200
  seed: 5
  factors:
    mass_error: {uniform: [-0.2, 0.2]}
    inertia_error: {uniform: [-0.2, 0.2]}
    impulse: {normal: [0.0, 0.05], size: 3}     # N s per axis
timeout_s: 900
