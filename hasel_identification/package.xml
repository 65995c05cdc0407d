<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>hasel_identification</name>
  <version>0.1.0</version>
  <description>HASEL model identification: data import (MCAP bags, CSV, .mat), replay, Levenberg-Marquardt fit; pure Python, no rclpy.</description>
  <maintainer email="maintainers@users.noreply.github.com">hasel maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>hasel_model</exec_depend>
  <exec_depend>hasel_ros</exec_depend>  <!-- topic names of the bags (hasel_ros.names) -->
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>

  <!-- not in rosdep: rosbags, mcap (bags) from requirements/python.txt -->
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
