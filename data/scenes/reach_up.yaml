name: reach_up
description: >
  A mission leg to a part straight above (issue 12): the arm points along the base's -x axis, so
  placing at [0.3, 0, 0.8] puts the base at pitch = pi/2 exactly, the Euler form's singularity.
  attitude_form so3: planned and flown in the rotation-vector chart (docs/model.md).
attitude_form: so3
bounds:
  position: {low: [-1.0, -1.0, -1.0], high: [2.0, 1.0, 1.5]}
start: {position: [0.0, 0.0, 0.0]}
goal:
  position: [0.3, 0.0, 0.485]          # [0.3, 0, 0.8] minus the retracted arm's 0.315 m, pointing up
  attitude: {rpy: [0.0, 1.5707963267948966, 0.0]}
  tolerance: 0.02
obstacles:
  ellipsoids:
    - {name: neighbour, center: [0.3, 0.0, 1.05], semi_axes: [0.05, 0.05, 0.05]}
