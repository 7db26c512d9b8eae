<?xml version="1.0"?>
<!-- Gymnasium InvertedPendulum-v5 (inverted_pendulum.xml): joints slider and hinge, plus the fixed tip frame at the pole's free end -->
<robot name="inverted_pendulum">
  <link name="base_link"/>
  <link name="slider_link">
    <visual>
      <origin xyz="0 0 0" rpy="0 1.5708 0"/>
      <geometry><cylinder radius="0.1" length="0.2"/></geometry>
    </visual>
  </link>
  <link name="hinge_link">
    <visual>
      <origin xyz="0 0 0.3" rpy="0 0 0"/>
      <geometry><cylinder radius="0.049" length="0.6"/></geometry>
    </visual>
  </link>
  <link name="tip_link">  <!-- a point of the body: the end point of its chain -->
    <visual><geometry><sphere radius="0.01"/></geometry></visual>
  </link>
  <joint name="slider" type="prismatic">
    <parent link="base_link"/>
    <child link="slider_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1" upper="1" effort="100" velocity="10"/>
  </joint>
  <joint name="hinge" type="revolute">
    <parent link="slider_link"/>
    <child link="hinge_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.5708" upper="1.5708" effort="100" velocity="10"/>
  </joint>
  <joint name="tip" type="fixed">
    <parent link="hinge_link"/>
    <child link="tip_link"/>
    <origin xyz="0.001 0 0.6" rpy="0 0 0"/>
  </joint>
</robot>
