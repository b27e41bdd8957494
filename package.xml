<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>aeroelastic_ros</name>
  <version>0.1.0</version>
  <description>Real-time aeroelastic response and flutter of swept wings (Marzocca, Librescu and Chiocchia): simulator, pulse injector, flutter monitor, MCAP recorder and rerun bridge.</description>
  <maintainer email="aeroelastic-ros@example.com">aeroelastic_ros developers</maintainer>
  <license>Apache-2.0</license>

  <!-- the interface package in this repository (interfaces/aeroelastic_msgs) -->
  <exec_depend>aeroelastic_msgs</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>ros2launch</exec_depend>
  <!-- rosdistro's rosdep/python.yaml: mcap-ros2-support (pip) -->
  <exec_depend>mcap-ros2-support</exec_depend>
  <!-- not in rosdistro: defined by this package's rosdep/aeroelastic_ros.yaml (README) -->
  <exec_depend>python3-mcap-pip</exec_depend>
  <exec_depend>python3-rerun-sdk-pip</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-hypothesis</test_depend>
  <test_depend>python3-rosbags-pip</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
