<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>fastslam_mrclam</name>
  <version>0.1.0</version>
  <description>Import of the UTIAS MRCLAM dataset: ROS-free parsing and conversion of a dataset folder, and import_mrclam, which writes it as a bag of the system's input topics ready to replay, with the noise parameters and odometry corrections of config/mrclam.yaml.</description>
  <maintainer email="maintainers@fastslam.example.org">FastSLAM maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>fastslam_msgs</exec_depend>
  <exec_depend>fastslam_bag</exec_depend>
  <exec_depend>fastslam_util</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-rosbags-pip</test_depend>
  <test_depend>python3-mcap-pip</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
