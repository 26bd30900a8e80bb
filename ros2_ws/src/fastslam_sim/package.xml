<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>fastslam_sim</name>
  <version>0.1.0</version>
  <description>World simulator of the multi-robot FastSLAM system: a ROS-free core (scenarios, motion and observation models of its own, the world) and the node that steps it and publishes each robot's odometry, landmark observations and ground truth; the shipped scenarios.</description>
  <maintainer email="maintainers@fastslam.example.org">FastSLAM maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>fastslam_msgs</exec_depend>
  <exec_depend>fastslam_util</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
