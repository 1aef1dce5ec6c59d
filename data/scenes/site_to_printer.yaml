# The paper's return leg: from the assembly site back to the 3D printer, past the pyramid.
# Parts: pyramid_layout(base_center=(2, 0, 0), spacing=0.25, levels=3) (6 + 3 + 1),
# each a spheroid of semi-axes 0.12 x 0.12 x 0.09 m; printer: a 0.5 m cube at the origin.
name: site_to_printer
robot: astrobee_arm
bounds:
  position: {low: [-1.0, -1.0, -1.0], high: [4.0, 4.0, 4.0]}
  attitude: {low: [-3.1416, -1.4, -3.1416], high: [3.1416, 1.4, 3.1416]}
  velocity: 0.2           # m/s per axis (Astrobee nominal flight mode)
  attitude_rate: 0.1745   # rad/s per axis (10 deg/s)
start:
  position: [3, 0, 0.2]
  attitude: [0.0, 0.0, 0.0]
goal:
  position: [0.75, 0, 0]
  attitude: [0.0, 0.0, 0.0]
  tolerance: 0.05
robot_radius: 0.25      # Astrobee flight software collision radius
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
