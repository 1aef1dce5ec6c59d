# Robot description: the URDF plus what a URDF cannot say. Sources: docs/model.md.
name: astrobee_arm
urdf: astrobee_arm.urdf
end_effector: end_effector
collision_radius: 0.25          # planners' sphere around the base centre (Astrobee flight software)
limits:                         # the paper does not limit actuation; bounds of nmpc-probes so MPC has a set U
  force: [1.5, 1.5, 1.5]        # N, body frame
  torque: [0.5, 0.5, 0.5]       # N m, body frame
  joint_torque: [0.5, 0.5]      # N m
