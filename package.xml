<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>evarobot_lowlevel</name>
  <version>0.1.0</version>
  <description>Low-level control of a differential-drive robot (DC motors, per-wheel PI) with online
    estimation of its payload, inertia and centre of mass; offline simulator and rosbag2 tools.</description>
  <maintainer email="dev@evarobot-lowlevel.invalid">evarobot_lowlevel developers</maintainer>
  <license>Apache-2.0</license>

  <!-- Every module the package imports, as rosdep keys (for rosdep install). -->
  <!-- ROS 2, for the nodes, `evarobot run` and `evarobot play` -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>tf2_msgs</exec_depend>  <!-- live /tf; without it (PyPI wheels) the bags still have /tf -->
  <!-- the launch file -->
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <!-- the core, the bag layer and the figures -->
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-ruamel.yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <!-- compiled kernels; without numba the same code runs as plain Python, slower -->
  <exec_depend>python3-numba</exec_depend>
  <!-- rosbag2 files without rosbag2; no system package, so the pip key -->
  <exec_depend>python3-rosbags-pip</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-scipy</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
