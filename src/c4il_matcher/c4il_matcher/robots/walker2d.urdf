<?xml version="1.0"?>
<!-- Gymnasium Walker2d-v5 (walker2d_v5.xml): joints rootx, rootz, rooty, thigh_joint, leg_joint, foot_joint, thigh_left_joint, leg_left_joint, foot_left_joint; fixed frames at the top of the torso and at both toes (the far end of each foot capsule) -->
<robot name="walker2d">
  <link name="base_link"/>
  <link name="rootx_link"/>
  <link name="rootz_link"/>
  <link name="rooty_link"/>
  <link name="head_link">  <!-- a point of the body: the top of the torso -->
    <visual><geometry><sphere radius="0.01"/></geometry></visual>
  </link>
  <link name="thigh_link"/>
  <link name="leg_link"/>
  <link name="foot_link"/>
  <link name="foot_tip_link">  <!-- a point of the body: the toe -->
    <visual><geometry><sphere radius="0.01"/></geometry></visual>
  </link>
  <link name="thigh_left_link"/>
  <link name="leg_left_link"/>
  <link name="foot_left_link"/>
  <link name="foot_left_tip_link">  <!-- a point of the body: the toe -->
    <visual><geometry><sphere radius="0.01"/></geometry></visual>
  </link>
  <!-- MuJoCo's rootz has ref="1.25": its joint value is the torso's height above the ground (1.25
       standing), so the slides start at the ground, not at the torso -->
  <joint name="rootx" type="prismatic">
    <parent link="base_link"/>
    <child link="rootx_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1000" upper="1000" effort="100" velocity="10"/>
  </joint>
  <joint name="rootz" type="prismatic">
    <parent link="rootx_link"/>
    <child link="rootz_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1000" upper="1000" effort="100" velocity="10"/>
  </joint>
  <joint name="rooty" type="continuous">
    <parent link="rootz_link"/>
    <child link="rooty_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
  </joint>
  <joint name="head" type="fixed">
    <parent link="rooty_link"/>
    <child link="head_link"/>
    <origin xyz="0 0 0.2" rpy="0 0 0"/>
  </joint>
  <joint name="thigh_joint" type="revolute">
    <parent link="rooty_link"/>
    <child link="thigh_link"/>
    <origin xyz="0 0 -0.2" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-2.618" upper="0" effort="100" velocity="10"/>
  </joint>
  <joint name="leg_joint" type="revolute">
    <parent link="thigh_link"/>
    <child link="leg_link"/>
    <origin xyz="0 0 -0.45" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-2.618" upper="0" effort="100" velocity="10"/>
  </joint>
  <joint name="foot_joint" type="revolute">
    <parent link="leg_link"/>
    <child link="foot_link"/>
    <origin xyz="0 0 -0.5" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-0.785" upper="0.785" effort="100" velocity="10"/>
  </joint>
  <joint name="foot_tip" type="fixed">
    <parent link="foot_link"/>
    <child link="foot_tip_link"/>
    <origin xyz="0.2 0 0" rpy="0 0 0"/>
  </joint>
  <joint name="thigh_left_joint" type="revolute">
    <parent link="rooty_link"/>
    <child link="thigh_left_link"/>
    <origin xyz="0 0 -0.2" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-2.618" upper="0" effort="100" velocity="10"/>
  </joint>
  <joint name="leg_left_joint" type="revolute">
    <parent link="thigh_left_link"/>
    <child link="leg_left_link"/>
    <origin xyz="0 0 -0.45" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-2.618" upper="0" effort="100" velocity="10"/>
  </joint>
  <joint name="foot_left_joint" type="revolute">
    <parent link="leg_left_link"/>
    <child link="foot_left_link"/>
    <origin xyz="0 0 -0.5" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-0.785" upper="0.785" effort="100" velocity="10"/>
  </joint>
  <joint name="foot_left_tip" type="fixed">
    <parent link="foot_left_link"/>
    <child link="foot_left_tip_link"/>
    <origin xyz="0.2 0 0" rpy="0 0 0"/>
  </joint>
</robot>
