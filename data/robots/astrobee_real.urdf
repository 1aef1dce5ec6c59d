<?xml version="1.0"?>
<!--
  Astrobee with its measured mass properties and the whole perching arm. Every number's source is in
  docs/model.md ("astrobee_real"); in short:
  * base: NASA astrobee flight software, astrobee/config/worlds/iss.config (INERTIA, measured
    2019-02-26, "freeflyer, no payloads, 4 batteries"): 9.583788668 kg, CoM (0.003713818,
    -0.000326347, -0.002532192) m, inertia diag(0.153427995, 0.14271405, 0.162302759) kg m^2;
  * perching arm (a payload, so not in the base's figure): description/description/urdf/
    macro_perching_arm.urdf.xacro masses (bay 0.3078, proximal 0.1623, distal 0.1033, the four gripper
    fingers 0.04 + 0.0116026 + 0.04 + 0.02285 kg), the bay's placement from model.urdf.xacro;
  * inertias and centres of mass: the xacro's are placeholders (0.02705 / 0.002705 kg m^2 isotropic
    for every link, origins at the joints), so each link is a uniform solid box of its xacro
    <collision> box, centred on that box; the four fingers (fixed here at mid-range of their joint
    limits) are lumped into the end-effector link.
  The arm's kinematic chain (root, axes, lengths, end-effector frame, collision shapes) is the paper
  model's (astrobee_arm.urdf), so the scenarios' arm angles mean the same thing on both robots.
  No payload at the gripper: add one with RobotModel.set_payload.
-->
<robot name="astrobee_real">
  <link name="base_link">
    <inertial>
      <origin xyz="0.003713818 -0.000326347 -0.002532192" rpy="0 0 0"/>
      <mass value="9.583788668"/>
      <inertia ixx="0.153427995" ixy="0" ixz="0" iyy="0.14271405" iyz="0" izz="0.162302759"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.32 0.32 0.32"/></geometry>
    </collision>
  </link>

  <!-- The arm's bay (inside the body: no collision shape of its own, the base box covers it). -->
  <joint name="arm_bay_joint" type="fixed">
    <parent link="base_link"/>
    <child link="arm_bay"/>
    <origin xyz="-0.01 0 -0.065" rpy="0 3.141592653589793 0"/>
  </joint>

  <link name="arm_bay">
    <inertial>
      <origin xyz="0 -0.038125 0" rpy="0 0 0"/>
      <mass value="0.3078"/>
      <inertia ixx="7.4490e-4" ixy="0" ixz="0" iyy="3.5891e-4" iyz="0" izz="8.0554e-4"/>
    </inertial>
  </link>

  <joint name="arm_proximal_joint" type="revolute">
    <parent link="base_link"/>
    <child link="arm_proximal_link"/>
    <origin xyz="-0.16 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-2.0944" upper="1.57079" effort="1.0" velocity="0.12"/>
  </joint>

  <link name="arm_proximal_link">
    <inertial>
      <origin xyz="-0.049625 -0.0022 0" rpy="0 0 0"/>
      <mass value="0.1623"/>
      <inertia ixx="8.6854e-5" ixy="0" ixz="0" iyy="2.2977e-4" iyz="0" izz="2.6799e-4"/>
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
    <limit lower="-1.57079" upper="1.57079" effort="1.0" velocity="0.12"/>
  </joint>

  <link name="arm_distal_link">
    <inertial>
      <origin xyz="0 0 -0.02" rpy="0 0 0"/>
      <mass value="0.1033"/>
      <inertia ixx="1.0794e-4" ixy="0" ixz="0" iyy="1.1418e-4" iyz="0" izz="9.0603e-5"/>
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

  <!-- The gripper: the xacro's four fingers lumped, their centre of mass where the xacro puts it
       ((-0.073369, 0.002547, -0.049614) m from the distal joint). -->
  <link name="end_effector">
    <inertial>
      <origin xyz="-0.018369 0.002547 -0.049614" rpy="0 0 0"/>
      <mass value="0.11445264"/>
      <inertia ixx="8.2893e-5" ixy="7.2936e-6" ixz="2.7967e-7" iyy="7.7641e-5" iyz="-2.3503e-6" izz="1.4805e-4"/>
    </inertial>
  </link>
</robot>
