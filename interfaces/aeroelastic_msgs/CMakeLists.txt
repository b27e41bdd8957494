cmake_minimum_required(VERSION 3.8)
project(aeroelastic_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(std_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/FlutterEstimate.msg"
  "msg/FlutterPrediction.msg"
  "msg/PulseEvent.msg"
  "msg/EventFeedback.msg"
  "msg/GustInput.msg"
  DEPENDENCIES builtin_interfaces std_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
