<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>kdf_analysis</name>
  <version>0.1.0</version>
  <description>kdf order tracking (live node and offline on bags), bags, plots and the kdf command line.</description>
  <maintainer email="kdf@example.com">kdf developers</maintainer>
  <license>Apache-2.0</license>

  <!-- What the modules import (test/test_package_xml.py checks it): ROS packages, -->
  <!-- then Python libraries by rosdep key (the -pip ones of kdf: tools/rosdep.yaml). -->
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>kdf_control</exec_depend>
  <exec_depend>kdf_msgs</exec_depend>
  <exec_depend>kdf_sim</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>python3-asammdf-pip</exec_depend>
  <exec_depend>python3-distributed-pip</exec_depend>
  <exec_depend>python3-foxglove-sdk-pip</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-mcap-pip</exec_depend>
  <exec_depend>python3-nptdms-pip</exec_depend>
  <exec_depend>python3-numba</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-opentorsion-pip</exec_depend>
  <exec_depend>python3-pandas</exec_depend>
  <exec_depend>python3-pydantic</exec_depend>
  <exec_depend>python3-rosbags-pip</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-websockets</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
