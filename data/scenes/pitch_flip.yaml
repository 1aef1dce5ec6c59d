name: pitch_flip
description: >
  A 180-degree pitch flip (upside down, facing back) while moving 1 m past a rock (issue 12).
  attitude_form so3: the planner's chart is centred half-way through the flip (docs/model.md).
attitude_form: so3
bounds:
  position: {low: [-1.0, -1.0, -1.0], high: [2.0, 1.0, 1.0]}
start: {position: [0.0, 0.0, 0.0]}
goal:
  position: [1.0, 0.0, 0.0]
  attitude: {rotation_vector: [0.0, 3.141592653589793, 0.0]}
  tolerance: 0.05
obstacles:
  ellipsoids:
    - {name: rock, center: [0.5, 0.6, 0.0], semi_axes: [0.1, 0.1, 0.1]}
