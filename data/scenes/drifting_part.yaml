# printer_to_site with a loose part drifting slowly across the assembly site: it enters the goal's
# neighbourhood at t ~ 22 s and has left it for good at t ~ 38 s (0.05 m/s along +y through the
# goal). A robot that arrives earlier and holds at the goal is hit; a plan must arrive after it has
# passed (or time its approach around it). Parts and printer as in printer_to_site.
name: drifting_part
description: printer_to_site with a part drifting slowly across the assembly site
robot: astrobee_arm
bounds:
  position: {low: [-1.0, -2.0, -1.0], high: [4.0, 2.0, 2.0]}
  attitude: {low: [-3.1416, -1.4, -3.1416], high: [3.1416, 1.4, 3.1416]}
  velocity: 0.2
  attitude_rate: 0.1745
start:
  position: [0.75, 0, 0]
goal:
  position: [3, 0, 0.2]
  tolerance: 0.05
robot_radius: 0.25
safety_factor: 1.0
obstacles:
  meshes:
    - {name: printer, box: [0.5, 0.5, 0.5], center: [0.0, 0.0, 0.0]}
  ellipsoids:
    - {name: part_0, center: [1.75, -0.144338, 0], semi_axes: [0.12, 0.12, 0.09]}
    - {name: part_1, center: [1.875, 0.0721688, 0], semi_axes: [0.12, 0.12, 0.09]}
    - {name: part_2, center: [2, 0.288675, 0], semi_axes: [0.12, 0.12, 0.09]}
    - {name: part_3, center: [2, -0.144338, 0], semi_axes: [0.12, 0.12, 0.09]}
    - {name: part_4, center: [2.125, 0.0721688, 0], semi_axes: [0.12, 0.12, 0.09]}
    - {name: part_5, center: [2.25, -0.144338, 0], semi_axes: [0.12, 0.12, 0.09]}
    - {name: part_6, center: [1.875, -0.0721688, 0.204124], semi_axes: [0.12, 0.12, 0.09]}
    - {name: part_7, center: [2, 0.144338, 0.204124], semi_axes: [0.12, 0.12, 0.09]}
    - {name: part_8, center: [2.125, -0.0721688, 0.204124], semi_axes: [0.12, 0.12, 0.09]}
    - {name: part_9, center: [2, 0, 0.408248], semi_axes: [0.12, 0.12, 0.09]}
    - name: drifter
      center: [3.0, -1.5, 0.2]
      semi_axes: [0.12, 0.12, 0.09]
      motion: {times: [0, 70], offsets: [[0, 0, 0], [0, 3.5, 0]]}
