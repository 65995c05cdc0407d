<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>hasel_bringup</name>
  <version>0.1.0</version>
  <description>Process runner for hasel graph YAML descriptions, the MCAP recorder node and the graph configurations.</description>
  <maintainer email="maintainers@users.noreply.github.com">hasel maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>hasel_interfaces</exec_depend>
  <exec_depend>hasel_ros</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>  <!-- its status on diagnostics -->
  <exec_depend>hasel_control</exec_depend>
  <exec_depend>hasel_estimation</exec_depend>
  <exec_depend>hasel_sim</exec_depend>
  <exec_depend>hasel_driver</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>launch</exec_depend>      <!-- launch/*.launch.py, *.launch.xml (ros2 launch) -->
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>launch_xml</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
