<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>hasel_driver</name>
  <version>0.1.0</version>
  <description>Real-rig driver for HASEL actuators (Trek 610E amplifier, Keyence laser, Modbus TCP DAQ) with a tested high-voltage output safety core and a DAQ emulator; publishes what the simulated plant publishes.</description>
  <maintainer email="maintainers@users.noreply.github.com">hasel maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>hasel_interfaces</exec_depend>
  <exec_depend>hasel_ros</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>  <!-- its status on diagnostics -->
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-pymodbus</exec_depend>
  <exec_depend>python3-numpy</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>hasel_model</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
