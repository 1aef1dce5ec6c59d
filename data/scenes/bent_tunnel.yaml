# An L-shaped tunnel (along +x, then along +y) with 0.09 m of play each way for the base centre,
# drawn by ompl_lqr.scene.families.generate('bent_tunnel', 3) and written out so the file is the layout.
name: bent_tunnel
description: L-shaped tunnel 2.4 m then 3.2 m, 0.09 m of play each way (families.generate('bent_tunnel', 3))
robot: astrobee_arm
bounds:
  position:
    low: [-0.5, -0.8359, -0.1]
    high: [3.1912, 3.7019, 0.1]
  velocity: 0.2
  attitude_rate: 0.1745
start:
  position: [0.0, 0.0, 0.0]
goal:
  position: [2.3552, 3.2019, 0.0]
  tolerance: 0.05
robot_radius: 0.25
obstacles:
  ellipsoids: []
  meshes:
  - name: south
    box: [5.6912, 1.5, 2.0]
    center: [1.3456, -1.086, 0.0]
  - name: east
    box: [1.5, 5.0379, 2.0]
    center: [3.4412, 2.183, 0.0]
  - name: inner
    box: [3.5192, 4.3659, 2.0]
    center: [0.2596, 2.519, 0.0]
