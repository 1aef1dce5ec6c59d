<?xml version="1.0"?>
<!--
  Astrobee with the mass properties measured in 2019 (NASA astrobee flight software,
  astrobee/config/worlds/iss.config: 9.5838 kg with 4 batteries, CoM (0.0037, -0.0003, -0.0025) m,
  inertia diag(0.153428, 0.142714, 0.162303) kg m^2) and the perching arm's link masses
  (macro_perching_arm.urdf.xacro: proximal 0.1623 kg, distal 0.1033 kg). Link inertias are thin-rod
  estimates m L^2 / 12 (the source gives none). No payload at the gripper: add one with
  RobotModel.set_payload. Sources: docs/model.md.
-->
<robot name="astrobee_real">
  <link name="base_link">
    <inertial>
      <origin xyz="0.0037 -0.0003 -0.0025" rpy="0 0 0"/>
      <mass value="9.5838"/>
      <inertia ixx="0.153428" ixy="0" ixz="0" iyy="0.142714" iyz="0" izz="0.162303"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.32 0.32 0.32"/></geometry>
    </collision>
  </link>

  <joint name="arm_proximal_joint" type="revolute">
    <parent link="base_link"/>
    <child link="arm_proximal_link"/>
    <origin xyz="-0.16 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-2.0944" upper="1.5708" effort="0.1" velocity="0.12"/>
  </joint>

  <link name="arm_proximal_link">
    <inertial>
      <origin xyz="-0.05 0 0" rpy="0 0 0"/>
      <mass value="0.1623"/>
      <inertia ixx="1.0e-5" ixy="0" ixz="0" iyy="1.3525e-4" iyz="0" izz="1.3525e-4"/>
    </inertial>
    <collision>
      <origin xyz="-0.05 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.02" length="0.100"/></geometry>
    </collision>
  </link>

  <joint name="arm_distal_joint" type="revolute">
    <parent link="arm_proximal_link"/>
    <child link="arm_distal_link"/>
    <origin xyz="-0.100 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.5708" upper="1.5708" effort="0.1" velocity="0.12"/>
  </joint>

  <link name="arm_distal_link">
    <inertial>
      <origin xyz="-0.0275 0 0" rpy="0 0 0"/>
      <mass value="0.1033"/>
      <inertia ixx="1.0e-5" ixy="0" ixz="0" iyy="2.6e-5" iyz="0" izz="2.6e-5"/>
    </inertial>
    <collision>
      <origin xyz="-0.0275 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.02" length="0.055"/></geometry>
    </collision>
  </link>

  <joint name="gripper_joint" type="fixed">
    <parent link="arm_distal_link"/>
    <child link="end_effector"/>
    <origin xyz="-0.055 0 0" rpy="0 0 0"/>
  </joint>

  <link name="end_effector"/>
</robot>
