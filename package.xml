<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>ins_health</name>
  <version>0.1.0</version>
  <description>Onboard health estimator for inertial navigation systems: a ROS 2 node (pure Rust, ros2-client on RustDDS) that runs a Kalman filter of the INS error model on z = V_INS - V_aid with an on-line interval identification of the gyro drift model, and publishes the estimates, the identified model and a health level (also on /diagnostics).</description>
  <maintainer email="ins-health@example.invalid">ins-health maintainers</maintainer>
  <license>Apache-2.0</license>

  <!-- Built by colcon with colcon-ros-cargo, which calls cargo-ament-build (cargo install
       cargo-ament-build). The node encodes its messages itself: nothing ROS is needed to
       build it, so every ROS package below is needed only to run and launch it. -->
  <exec_depend>ins_health_msgs</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <!-- launch/ -->
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>launch_xml</exec_depend>
  <exec_depend>diagnostic_aggregator</exec_depend>

  <export>
    <build_type>ament_cargo</build_type>
  </export>
</package>
