# A slalom of four alternating ellipsoidal gates, drawn by ompl_lqr.scene.families.generate('gates', 5)
# and written out so the file is the layout: each gate a flat ellipsoid across the workspace but for
# a 0.35-0.5 m gap (for the base centre) on alternating sides.
name: slalom
description: slalom through 4 alternating ellipsoidal gates (families.generate('gates', 5))
robot: astrobee_arm
bounds:
  position:
    low: [-1.0, -1.5, -1.0]
    high: [7.8927, 1.5, 1.0]
  velocity: 0.2
  attitude_rate: 0.1745
start:
  position: [-0.5, -0.4547, 0.0]
goal:
  position: [7.3927, -0.4512, 0.0]
  tolerance: 0.05
robot_radius: 0.25
obstacles:
  ellipsoids:
  - name: gate0
    center: [0.8616, 1.0714, 0.0]
    semi_axes: [0.08, 1.9286, 2.0]
  - name: gate1
    center: [2.5848, -1.054, 0.0]
    semi_axes: [0.08, 1.946, 2.0]
  - name: gate2
    center: [4.3079, 1.0788, 0.0]
    semi_axes: [0.08, 1.9212, 2.0]
  - name: gate3
    center: [6.0311, -1.0806, 0.0]
    semi_axes: [0.08, 1.9194, 2.0]
  meshes: []
