<?xml version="1.0"?>
<!-- Gymnasium Ant-v5 (ant.xml): free joint root (the base frame), hip_1..4, ankle_1..4, and fixed frames foot_1..4 at the leg ends -->
<robot name="ant">
  <link name="base_link"/>
  <link name="root_link"/>
  <link name="hip_1_link"/>
  <link name="ankle_1_link"/>
  <link name="foot_1_link">  <!-- a point of the body: the end point of its chain -->
    <visual><geometry><sphere radius="0.01"/></geometry></visual>
  </link>
  <link name="hip_2_link"/>
  <link name="ankle_2_link"/>
  <link name="foot_2_link">  <!-- a point of the body: the end point of its chain -->
    <visual><geometry><sphere radius="0.01"/></geometry></visual>
  </link>
  <link name="hip_3_link"/>
  <link name="ankle_3_link"/>
  <link name="foot_3_link">  <!-- a point of the body: the end point of its chain -->
    <visual><geometry><sphere radius="0.01"/></geometry></visual>
  </link>
  <link name="hip_4_link"/>
  <link name="ankle_4_link"/>
  <link name="foot_4_link">  <!-- a point of the body: the end point of its chain -->
    <visual><geometry><sphere radius="0.01"/></geometry></visual>
  </link>
  <joint name="root" type="floating">
    <parent link="base_link"/>
    <child link="root_link"/>
    <origin xyz="0 0 0.75" rpy="0 0 0"/>
  </joint>
  <joint name="hip_1" type="revolute">
    <parent link="root_link"/>
    <child link="hip_1_link"/>
    <origin xyz="0.2 0.2 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.523599" upper="0.523599" effort="100" velocity="10"/>
  </joint>
  <joint name="ankle_1" type="revolute">
    <parent link="hip_1_link"/>
    <child link="ankle_1_link"/>
    <origin xyz="0.2 0.2 0" rpy="0 0 0"/>
    <axis xyz="-0.707107 0.707107 0"/>
    <limit lower="0.523599" upper="1.22173" effort="100" velocity="10"/>
  </joint>
  <joint name="foot_1" type="fixed">
    <parent link="ankle_1_link"/>
    <child link="foot_1_link"/>
    <origin xyz="0.4 0.4 0" rpy="0 0 0"/>
  </joint>
  <joint name="hip_2" type="revolute">
    <parent link="root_link"/>
    <child link="hip_2_link"/>
    <origin xyz="-0.2 0.2 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.523599" upper="0.523599" effort="100" velocity="10"/>
  </joint>
  <joint name="ankle_2" type="revolute">
    <parent link="hip_2_link"/>
    <child link="ankle_2_link"/>
    <origin xyz="-0.2 0.2 0" rpy="0 0 0"/>
    <axis xyz="0.707107 0.707107 0"/>
    <limit lower="-1.22173" upper="-0.523599" effort="100" velocity="10"/>
  </joint>
  <joint name="foot_2" type="fixed">
    <parent link="ankle_2_link"/>
    <child link="foot_2_link"/>
    <origin xyz="-0.4 0.4 0" rpy="0 0 0"/>
  </joint>
  <joint name="hip_3" type="revolute">
    <parent link="root_link"/>
    <child link="hip_3_link"/>
    <origin xyz="-0.2 -0.2 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.523599" upper="0.523599" effort="100" velocity="10"/>
  </joint>
  <joint name="ankle_3" type="revolute">
    <parent link="hip_3_link"/>
    <child link="ankle_3_link"/>
    <origin xyz="-0.2 -0.2 0" rpy="0 0 0"/>
    <axis xyz="-0.707107 0.707107 0"/>
    <limit lower="-1.22173" upper="-0.523599" effort="100" velocity="10"/>
  </joint>
  <joint name="foot_3" type="fixed">
    <parent link="ankle_3_link"/>
    <child link="foot_3_link"/>
    <origin xyz="-0.4 -0.4 0" rpy="0 0 0"/>
  </joint>
  <joint name="hip_4" type="revolute">
    <parent link="root_link"/>
    <child link="hip_4_link"/>
    <origin xyz="0.2 -0.2 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.523599" upper="0.523599" effort="100" velocity="10"/>
  </joint>
  <joint name="ankle_4" type="revolute">
    <parent link="hip_4_link"/>
    <child link="ankle_4_link"/>
    <origin xyz="0.2 -0.2 0" rpy="0 0 0"/>
    <axis xyz="0.707107 0.707107 0"/>
    <limit lower="0.523599" upper="1.22173" effort="100" velocity="10"/>
  </joint>
  <joint name="foot_4" type="fixed">
    <parent link="ankle_4_link"/>
    <child link="foot_4_link"/>
    <origin xyz="0.4 -0.4 0" rpy="0 0 0"/>
  </joint>
</robot>
