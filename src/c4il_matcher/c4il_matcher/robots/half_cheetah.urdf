<?xml version="1.0"?>
<!-- Gymnasium HalfCheetah-v5 (half_cheetah.xml): joints rootx, rootz, rooty, bthigh, bshin, bfoot, fthigh, fshin, ffoot; fixed frames at the head and at both feet's ends -->
<robot name="half_cheetah">
  <link name="base_link"/>
  <link name="rootx_link"/>
  <link name="rootz_link"/>
  <link name="rooty_link"/>
  <link name="head_link">  <!-- a point of the body: the end point of its chain -->
    <visual><geometry><sphere radius="0.01"/></geometry></visual>
  </link>
  <link name="bthigh_link"/>
  <link name="bshin_link"/>
  <link name="bfoot_link"/>
  <link name="bfoot_tip_link">  <!-- a point of the body: the end point of its chain -->
    <visual><geometry><sphere radius="0.01"/></geometry></visual>
  </link>
  <link name="fthigh_link"/>
  <link name="fshin_link"/>
  <link name="ffoot_link"/>
  <link name="ffoot_tip_link">  <!-- a point of the body: the end point of its chain -->
    <visual><geometry><sphere radius="0.01"/></geometry></visual>
  </link>
  <joint name="rootx" type="prismatic">
    <parent link="base_link"/>
    <child link="rootx_link"/>
    <origin xyz="0 0 0.7" rpy="0 0 0"/>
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
    <origin xyz="0.714649 0 0.196724" rpy="0 0 0"/>
  </joint>
  <joint name="bthigh" type="revolute">
    <parent link="rooty_link"/>
    <child link="bthigh_link"/>
    <origin xyz="-0.5 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.52" upper="1.05" effort="100" velocity="10"/>
  </joint>
  <joint name="bshin" type="revolute">
    <parent link="bthigh_link"/>
    <child link="bshin_link"/>
    <origin xyz="0.16 0 -0.25" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.785" upper="0.785" effort="100" velocity="10"/>
  </joint>
  <joint name="bfoot" type="revolute">
    <parent link="bshin_link"/>
    <child link="bfoot_link"/>
    <origin xyz="-0.28 0 -0.14" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.4" upper="0.785" effort="100" velocity="10"/>
  </joint>
  <joint name="bfoot_tip" type="fixed">
    <parent link="bfoot_link"/>
    <child link="bfoot_tip_link"/>
    <origin xyz="0.0550728 0 -0.187594" rpy="0 0 0"/>
  </joint>
  <joint name="fthigh" type="revolute">
    <parent link="rooty_link"/>
    <child link="fthigh_link"/>
    <origin xyz="0.5 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1" upper="0.7" effort="100" velocity="10"/>
  </joint>
  <joint name="fshin" type="revolute">
    <parent link="fthigh_link"/>
    <child link="fshin_link"/>
    <origin xyz="-0.14 0 -0.24" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.2" upper="0.87" effort="100" velocity="10"/>
  </joint>
  <joint name="ffoot" type="revolute">
    <parent link="fshin_link"/>
    <child link="ffoot_link"/>
    <origin xyz="0.13 0 -0.18" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.5" upper="0.5" effort="100" velocity="10"/>
  </joint>
  <joint name="ffoot_tip" type="fixed">
    <parent link="ffoot_link"/>
    <child link="ffoot_tip_link"/>
    <origin xyz="0.084525 0 -0.127773" rpy="0 0 0"/>
  </joint>
</robot>
