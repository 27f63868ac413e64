<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>kdf_control</name>
  <version>0.1.0</version>
  <description>kdf synthesis, lookup tables and the controller node that schedules eccentricity and phase.</description>
  <maintainer email="kdf@example.com">kdf developers</maintainer>
  <license>Apache-2.0</license>

  <!-- What the modules import (test/test_package_xml.py checks it): ROS packages, -->
  <!-- then Python libraries by rosdep key (the -pip ones of kdf: tools/rosdep.yaml). -->
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>kdf_msgs</exec_depend>
  <exec_depend>kdf_sim</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-pymoo-pip</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
