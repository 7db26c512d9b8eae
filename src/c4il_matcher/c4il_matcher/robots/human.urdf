<?xml version="1.0"?>
<!-- A human skeleton (20 nodes), 1.75 m tall, standing: z up, facing +x, y to the left; one revolute joint stands for each anatomical joint -->
<robot name="human">
  <link name="base_link"/>
  <link name="pelvis_link"/>
  <link name="spine_link"/>
  <link name="neck_link"/>
  <link name="head_top_link">  <!-- a point of the body: the end point of its chain -->
    <visual><geometry><sphere radius="0.01"/></geometry></visual>
  </link>
  <link name="left_shoulder_link"/>
  <link name="left_elbow_link"/>
  <link name="left_wrist_link"/>
  <link name="left_hand_tip_link">  <!-- a point of the body: the end point of its chain -->
    <visual><geometry><sphere radius="0.01"/></geometry></visual>
  </link>
  <link name="right_shoulder_link"/>
  <link name="right_elbow_link"/>
  <link name="right_wrist_link"/>
  <link name="right_hand_tip_link">  <!-- a point of the body: the end point of its chain -->
    <visual><geometry><sphere radius="0.01"/></geometry></visual>
  </link>
  <link name="left_hip_link"/>
  <link name="left_knee_link"/>
  <link name="left_ankle_link"/>
  <link name="left_toe_tip_link">  <!-- a point of the body: the end point of its chain -->
    <visual><geometry><sphere radius="0.01"/></geometry></visual>
  </link>
  <link name="right_hip_link"/>
  <link name="right_knee_link"/>
  <link name="right_ankle_link"/>
  <link name="right_toe_tip_link">  <!-- a point of the body: the end point of its chain -->
    <visual><geometry><sphere radius="0.01"/></geometry></visual>
  </link>
  <joint name="pelvis" type="floating">
    <parent link="base_link"/>
    <child link="pelvis_link"/>
    <origin xyz="0 0 1" rpy="0 0 0"/>
  </joint>
  <joint name="spine" type="revolute">
    <parent link="pelvis_link"/>
    <child link="spine_link"/>
    <origin xyz="0 0 0.2" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.5708" upper="1.5708" effort="100" velocity="10"/>
  </joint>
  <joint name="neck" type="revolute">
    <parent link="spine_link"/>
    <child link="neck_link"/>
    <origin xyz="0 0 0.32" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.5708" upper="1.5708" effort="100" velocity="10"/>
  </joint>
  <joint name="head_top" type="fixed">
    <parent link="neck_link"/>
    <child link="head_top_link"/>
    <origin xyz="0.02 0 0.23" rpy="0 0 0"/>
  </joint>
  <joint name="left_shoulder" type="revolute">
    <parent link="spine_link"/>
    <child link="left_shoulder_link"/>
    <origin xyz="0 0.19 0.25" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-3.14159" upper="3.14159" effort="100" velocity="10"/>
  </joint>
  <joint name="left_elbow" type="revolute">
    <parent link="left_shoulder_link"/>
    <child link="left_elbow_link"/>
    <origin xyz="0 0 -0.3" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.6" upper="0" effort="100" velocity="10"/>
  </joint>
  <joint name="left_wrist" type="revolute">
    <parent link="left_elbow_link"/>
    <child link="left_wrist_link"/>
    <origin xyz="0 0 -0.26" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.2" upper="1.2" effort="100" velocity="10"/>
  </joint>
  <joint name="left_hand_tip" type="fixed">
    <parent link="left_wrist_link"/>
    <child link="left_hand_tip_link"/>
    <origin xyz="0 0 -0.18" rpy="0 0 0"/>
  </joint>
  <joint name="right_shoulder" type="revolute">
    <parent link="spine_link"/>
    <child link="right_shoulder_link"/>
    <origin xyz="0 -0.19 0.25" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-3.14159" upper="3.14159" effort="100" velocity="10"/>
  </joint>
  <joint name="right_elbow" type="revolute">
    <parent link="right_shoulder_link"/>
    <child link="right_elbow_link"/>
    <origin xyz="0 0 -0.3" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.6" upper="0" effort="100" velocity="10"/>
  </joint>
  <joint name="right_wrist" type="revolute">
    <parent link="right_elbow_link"/>
    <child link="right_wrist_link"/>
    <origin xyz="0 0 -0.26" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.2" upper="1.2" effort="100" velocity="10"/>
  </joint>
  <joint name="right_hand_tip" type="fixed">
    <parent link="right_wrist_link"/>
    <child link="right_hand_tip_link"/>
    <origin xyz="0 0 -0.18" rpy="0 0 0"/>
  </joint>
  <joint name="left_hip" type="revolute">
    <parent link="pelvis_link"/>
    <child link="left_hip_link"/>
    <origin xyz="0 0.1 -0.05" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2" upper="0.5" effort="100" velocity="10"/>
  </joint>
  <joint name="left_knee" type="revolute">
    <parent link="left_hip_link"/>
    <child link="left_knee_link"/>
    <origin xyz="0 0 -0.44" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="0" upper="2.4" effort="100" velocity="10"/>
  </joint>
  <joint name="left_ankle" type="revolute">
    <parent link="left_knee_link"/>
    <child link="left_ankle_link"/>
    <origin xyz="0 0 -0.43" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.8" upper="0.8" effort="100" velocity="10"/>
  </joint>
  <joint name="left_toe_tip" type="fixed">
    <parent link="left_ankle_link"/>
    <child link="left_toe_tip_link"/>
    <origin xyz="0.16 0 -0.07" rpy="0 0 0"/>
  </joint>
  <joint name="right_hip" type="revolute">
    <parent link="pelvis_link"/>
    <child link="right_hip_link"/>
    <origin xyz="0 -0.1 -0.05" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2" upper="0.5" effort="100" velocity="10"/>
  </joint>
  <joint name="right_knee" type="revolute">
    <parent link="right_hip_link"/>
    <child link="right_knee_link"/>
    <origin xyz="0 0 -0.44" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="0" upper="2.4" effort="100" velocity="10"/>
  </joint>
  <joint name="right_ankle" type="revolute">
    <parent link="right_knee_link"/>
    <child link="right_ankle_link"/>
    <origin xyz="0 0 -0.43" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.8" upper="0.8" effort="100" velocity="10"/>
  </joint>
  <joint name="right_toe_tip" type="fixed">
    <parent link="right_ankle_link"/>
    <child link="right_toe_tip_link"/>
    <origin xyz="0.16 0 -0.07" rpy="0 0 0"/>
  </joint>
</robot>
