<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>parabot_model</name>
  <version>0.1.0</version>
  <description>Geometry, inverse kinematics, Jacobian, dynamics, sizing and URDF of the parabot
    parallelogram arm (pure Python library, no ROS dependency in its modules).</description>
  <maintainer email="maintainers@parabot.dev">parabot maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-scipy</exec_depend>  <!-- identification: filters, splines, optimiser; follow: splines through points -->
  <exec_depend>python3-cvxpy-pip</exec_depend>  <!-- identification: the consistency SDP -->
  <exec_depend>python3-sympy</exec_depend>  <!-- codegen_dynamics: regenerates the fast path -->
  <!-- pip keys, defined in ros_ws/rosdep.yaml (rosdistro has none) -->
  <exec_depend>python3-ruckig-pip</exec_depend>
  <exec_depend>python3-numba-pip</exec_depend>  <!-- collision: compiled distance kernels -->
  <exec_depend>python3-ompl-pip</exec_depend>  <!-- motion_planning: OMPL planners -->

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-hypothesis</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
