<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>parabot_control</name>
  <version>0.1.0</version>
  <description>rclpy nodes of the parabot arm: simulation, IK service, trajectory action,
    computed-torque feedforward, MCAP recording and replay.</description>
  <maintainer email="maintainers@parabot.dev">parabot maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>shape_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <!-- pip key, defined in ros_ws/rosdep.yaml (rosdistro has none) -->
  <exec_depend>python3-mcap-pip</exec_depend>
  <exec_depend>parabot_interfaces</exec_depend>
  <exec_depend>parabot_model</exec_depend>
  <!-- viz_node (foxglove-sdk) and render (Pillow, imageio-ffmpeg); the pip keys are defined
       in ros_ws/rosdep.yaml -->
  <exec_depend>python3-foxglove-sdk-pip</exec_depend>
  <exec_depend>python3-pil</exec_depend>
  <exec_depend>python3-imageio-ffmpeg-pip</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-websockets</test_depend>
  <test_depend>python3-protobuf</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
