cmake_minimum_required(VERSION 3.8)
project(tracked_ems_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(std_msgs REQUIRED)

# Keep this list in step with msg/ (test/test_package.py checks it).
set(msg_files
  "msg/SpeedProfile.msg"
  "msg/VelocityForecast.msg"
  "msg/GensetSetpoint.msg"
  "msg/GensetState.msg"
  "msg/EmsDecision.msg"
  "msg/ChargePlan.msg"
)

rosidl_generate_interfaces(${PROJECT_NAME}
  ${msg_files}
  DEPENDENCIES builtin_interfaces std_msgs
)

# The .msg sources also go to share/tracked_ems_msgs/msg (rosidl does that), where
# tracked_ems.bags.typestore finds them when the source tree is not at hand.
ament_export_dependencies(rosidl_default_runtime)
ament_package()
