cmake_minimum_required(VERSION 3.8)
project(parabot_interfaces)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(geometry_msgs REQUIRED)
find_package(sensor_msgs REQUIRED)
find_package(trajectory_msgs REQUIRED)
find_package(action_msgs REQUIRED)
find_package(std_msgs REQUIRED)
find_package(shape_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "srv/SolveIK.srv"
  "srv/ComputeFK.srv"
  "action/Move.action"
  "msg/JointTolerance.msg"
  "action/FollowTrajectory.action"
  "msg/CartesianWaypoint.msg"
  "srv/ComputeCartesianPath.srv"
  "msg/SceneObject.msg"
  "srv/ApplyScene.srv"
  DEPENDENCIES builtin_interfaces geometry_msgs sensor_msgs trajectory_msgs action_msgs std_msgs
    shape_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
