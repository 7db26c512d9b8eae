<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>c4il_learner</name>
  <version>0.1.0</version>
  <description>PPO learner node, experiments and the c4il command line of C4IL.</description>
  <maintainer email="c4il@example.com">C4IL developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>c4il_msgs</exec_depend>
  <exec_depend>c4il_sim</exec_depend>
  <exec_depend>c4il_matcher</exec_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
