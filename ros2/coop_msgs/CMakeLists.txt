cmake_minimum_required(VERSION 3.8)
project(coop_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/ItsPduHeader.msg"
  "msg/StationType.msg"
  "msg/Motion.msg"
  "msg/Cam.msg"
  "msg/ActionId.msg"
  "msg/ManagementContainer.msg"
  "msg/CauseCode.msg"
  "msg/SubCauseCode.msg"
  "msg/SituationContainer.msg"
  "msg/Denm.msg"
  "msg/SensorInformation.msg"
  "msg/PerceivedObject.msg"
  "msg/Cpm.msg"
  "msg/ManeuverContainer.msg"
  "msg/Mcm.msg"
  "msg/AckMcm.msg"
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
