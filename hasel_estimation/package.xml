<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>hasel_estimation</name>
  <version>0.1.0</version>
  <description>Port-Hamiltonian state estimator for a curling HASEL actuator: rclpy-free core and the estimator node.</description>
  <maintainer email="maintainers@users.noreply.github.com">hasel maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>hasel_interfaces</exec_depend>
  <exec_depend>hasel_ros</exec_depend>  <!-- the graph contract: names, QoS, parameters, spin -->
  <exec_depend>diagnostic_msgs</exec_depend>  <!-- its status on diagnostics -->
  <exec_depend>hasel_model</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
