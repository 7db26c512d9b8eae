<?xml version="1.0"?>
<!-- A cart-pole like Gymnasium CartPole-v1: a cart on a rail (track +-2.4 m), a 1 m pole hinged on top of the cart -->
<robot name="cartpole">
  <link name="base_link"/>
  <link name="cart_slider_link">
    <visual>
      <geometry><box size="0.5 0.3 0.15"/></geometry>
    </visual>
  </link>
  <link name="pole_hinge_link">
    <visual>
      <origin xyz="0 0 0.5" rpy="0 0 0"/>
      <geometry><cylinder radius="0.025" length="1"/></geometry>
    </visual>
  </link>
  <link name="pole_tip_link">  <!-- a point of the body: the end point of its chain -->
    <visual><geometry><sphere radius="0.01"/></geometry></visual>
  </link>
  <joint name="cart_slider" type="prismatic">
    <parent link="base_link"/>
    <child link="cart_slider_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-2.4" upper="2.4" effort="100" velocity="10"/>
  </joint>
  <joint name="pole_hinge" type="revolute">
    <parent link="cart_slider_link"/>
    <child link="pole_hinge_link"/>
    <origin xyz="0 0 0.075" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.5708" upper="1.5708" effort="100" velocity="10"/>
  </joint>
  <joint name="pole_tip" type="fixed">
    <parent link="pole_hinge_link"/>
    <child link="pole_tip_link"/>
    <origin xyz="0 0 1" rpy="0 0 0"/>
  </joint>
</robot>
