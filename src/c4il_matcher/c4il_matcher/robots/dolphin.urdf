<?xml version="1.0"?>
<!-- A dolphin skeleton (13 nodes), 2.4 m long, described upright (body axis along z, rostrum up, flukes down) to share the human skeleton's up direction -->
<robot name="dolphin">
  <link name="base_link"/>
  <link name="root_link"/>
  <link name="neck_link"/>
  <link name="rostrum_tip_link">  <!-- a point of the body: the end point of its chain -->
    <visual><geometry><sphere radius="0.01"/></geometry></visual>
  </link>
  <link name="left_flipper_link"/>
  <link name="left_flipper_tip_link">  <!-- a point of the body: the end point of its chain -->
    <visual><geometry><sphere radius="0.01"/></geometry></visual>
  </link>
  <link name="right_flipper_link"/>
  <link name="right_flipper_tip_link">  <!-- a point of the body: the end point of its chain -->
    <visual><geometry><sphere radius="0.01"/></geometry></visual>
  </link>
  <link name="dorsal_fin_tip_link">  <!-- a point of the body: the end point of its chain -->
    <visual><geometry><sphere radius="0.01"/></geometry></visual>
  </link>
  <link name="tail_1_link"/>
  <link name="tail_2_link"/>
  <link name="fluke_link"/>
  <link name="left_fluke_tip_link">  <!-- a point of the body: the end point of its chain -->
    <visual><geometry><sphere radius="0.01"/></geometry></visual>
  </link>
  <link name="right_fluke_tip_link">  <!-- a point of the body: the end point of its chain -->
    <visual><geometry><sphere radius="0.01"/></geometry></visual>
  </link>
  <joint name="root" type="floating">
    <parent link="base_link"/>
    <child link="root_link"/>
    <origin xyz="0 0 1.2" rpy="0 0 0"/>
  </joint>
  <joint name="neck" type="revolute">
    <parent link="root_link"/>
    <child link="neck_link"/>
    <origin xyz="0.05 0 0.55" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.5" upper="0.5" effort="100" velocity="10"/>
  </joint>
  <joint name="rostrum_tip" type="fixed">
    <parent link="neck_link"/>
    <child link="rostrum_tip_link"/>
    <origin xyz="0.12 0 0.4" rpy="0 0 0"/>
  </joint>
  <joint name="left_flipper" type="revolute">
    <parent link="root_link"/>
    <child link="left_flipper_link"/>
    <origin xyz="0.12 0.17 0.35" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1" upper="1" effort="100" velocity="10"/>
  </joint>
  <joint name="left_flipper_tip" type="fixed">
    <parent link="left_flipper_link"/>
    <child link="left_flipper_tip_link"/>
    <origin xyz="-0.05 0.3 -0.22" rpy="0 0 0"/>
  </joint>
  <joint name="right_flipper" type="revolute">
    <parent link="root_link"/>
    <child link="right_flipper_link"/>
    <origin xyz="0.12 -0.17 0.35" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1" upper="1" effort="100" velocity="10"/>
  </joint>
  <joint name="right_flipper_tip" type="fixed">
    <parent link="right_flipper_link"/>
    <child link="right_flipper_tip_link"/>
    <origin xyz="-0.05 -0.3 -0.22" rpy="0 0 0"/>
  </joint>
  <joint name="dorsal_fin_tip" type="fixed">
    <parent link="root_link"/>
    <child link="dorsal_fin_tip_link"/>
    <origin xyz="-0.35 0 0.05" rpy="0 0 0"/>
  </joint>
  <joint name="tail_1" type="revolute">
    <parent link="root_link"/>
    <child link="tail_1_link"/>
    <origin xyz="0 0 -0.45" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.6" upper="0.6" effort="100" velocity="10"/>
  </joint>
  <joint name="tail_2" type="revolute">
    <parent link="tail_1_link"/>
    <child link="tail_2_link"/>
    <origin xyz="0 0 -0.35" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.6" upper="0.6" effort="100" velocity="10"/>
  </joint>
  <joint name="fluke" type="revolute">
    <parent link="tail_2_link"/>
    <child link="fluke_link"/>
    <origin xyz="0 0 -0.25" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.8" upper="0.8" effort="100" velocity="10"/>
  </joint>
  <joint name="left_fluke_tip" type="fixed">
    <parent link="fluke_link"/>
    <child link="left_fluke_tip_link"/>
    <origin xyz="0 0.3 -0.12" rpy="0 0 0"/>
  </joint>
  <joint name="right_fluke_tip" type="fixed">
    <parent link="fluke_link"/>
    <child link="right_fluke_tip_link"/>
    <origin xyz="0 -0.3 -0.12" rpy="0 0 0"/>
  </joint>
</robot>
