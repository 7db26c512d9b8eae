<?xml version="1.0"?>
<!-- Gymnasium InvertedDoublePendulum-v5 (inverted_double_pendulum.xml): joints slider, hinge, hinge2, plus the fixed tip frame (the model's site 'tip') -->
<robot name="inverted_double_pendulum">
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
      <geometry><cylinder radius="0.045" length="0.6"/></geometry>
    </visual>
  </link>
  <link name="hinge2_link">
    <visual>
      <origin xyz="0 0 0.3" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.6"/></geometry>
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
  <joint name="hinge" type="continuous">
    <parent link="slider_link"/>
    <child link="hinge_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
  </joint>
  <joint name="hinge2" type="continuous">
    <parent link="hinge_link"/>
    <child link="hinge2_link"/>
    <origin xyz="0 0 0.6" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
  </joint>
  <joint name="tip" type="fixed">
    <parent link="hinge2_link"/>
    <child link="tip_link"/>
    <origin xyz="0 0 0.6" rpy="0 0 0"/>
  </joint>
</robot>
