<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>hasel_ros</name>
  <version>0.1.0</version>
  <description>The hasel graph's one contract: topic and service names and types, QoS pairs, stamp helpers, parameter tables, the node start-up/spin helper and the raw-CDR readers.</description>
  <maintainer email="maintainers@users.noreply.github.com">hasel maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>  <!-- diagnostics: every node's status -->
  <exec_depend>hasel_interfaces</exec_depend>
  <exec_depend>hasel_model</exec_depend>  <!-- model_params.load_parameters -->
  <exec_depend>python3-numpy</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
