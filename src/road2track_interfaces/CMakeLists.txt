cmake_minimum_required(VERSION 3.8)
project(road2track_interfaces)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/Abort.msg"
  "msg/CanFrame.msg"
  "msg/MiscPrompt.msg"
  "msg/MiscRating.msg"
  "msg/MsdvAxis.msg"
  "msg/MsdvState.msg"
  "msg/NdrtCount.msg"
  "msg/Plan.msg"
  "msg/PlanPoint.msg"
  "msg/PlanTarget.msg"
  "msg/SessionInfo.msg"
  "msg/VehicleState.msg"
  "srv/SubmitMisc.srv"
  DEPENDENCIES std_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
