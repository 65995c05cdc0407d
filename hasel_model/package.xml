<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>hasel_model</name>
  <version>0.1.0</version>
  <description>Port-Hamiltonian model of HASEL actuators (curling chain of Cisneros et al., IFAC 2024): parameters, geometry, Hamiltonian, structure, equilibria, integrators, compiled fast path; pure numpy/scipy.</description>
  <maintainer email="maintainers@users.noreply.github.com">hasel maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <!-- optional, not in rosdep: numba compiles the fast path (requirements/python.txt) -->
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
