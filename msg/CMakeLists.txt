cmake_minimum_required(VERSION 3.8)
project(ins_health_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(std_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/ChannelHealth.msg"
  "msg/ChannelTruth.msg"
  "msg/InputCount.msg"
  "msg/InputCounters.msg"
  "msg/InsHealth.msg"
  "msg/NominalChannel.msg"
  "msg/NominalEstimate.msg"
  "msg/SimTruth.msg"
  DEPENDENCIES builtin_interfaces std_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
