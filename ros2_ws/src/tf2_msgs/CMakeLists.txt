# The messages of tf2_msgs, for a machine without a ROS 2 installation (the PyPI wheels have no
# tf2_msgs). Same package name, type names and fields as upstream tf2_msgs (geometry2), so the
# type hashes are the same and real tf2 tools interoperate. tools/setup.sh builds it only when
# no other tf2_msgs is in the ament index; on a full installation that one is used.
cmake_minimum_required(VERSION 3.8)
project(tf2_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(geometry_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/TF2Error.msg"
  "msg/TFMessage.msg"
  DEPENDENCIES geometry_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
