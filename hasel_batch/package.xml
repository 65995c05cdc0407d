<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>hasel_batch</name>
  <version>0.1.0</version>
  <description>Batch identification and diagnosis of an archive of HASEL records on Dask (a LocalCluster by default, an existing cluster by address); pure Python, no rclpy.</description>
  <maintainer email="maintainers@users.noreply.github.com">hasel maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>hasel_model</exec_depend>
  <exec_depend>hasel_identification</exec_depend>
  <exec_depend>hasel_diagnosis</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <!-- dask.distributed: pinned in requirements/python.txt (no rosdep key for the pinned version) -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
