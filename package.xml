<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>rlfj_control</name>
  <version>0.1.0</version>
  <description>Robust tracking control of rigid-link flexible-joint robots with two actuators per joint: controller, plant simulator, fault injector, MCAP recorder and bringup.</description>
  <maintainer email="maintainers@rlfj.example.org">rlfj maintainers</maintainer>
  <license>Apache-2.0</license>

  <depend>rclpy</depend>
  <depend>rcl_interfaces</depend>
  <depend>std_msgs</depend>
  <depend>sensor_msgs</depend>
  <depend>rosgraph_msgs</depend>
  <depend>diagnostic_msgs</depend>
  <depend>rlfj_msgs</depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-numba</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <!-- scipy: the controller's anti-windup copy (core/anti_windup.py) and the tools; matplotlib
       and tqdm: the tools (figures, tune). rosbags and mcap, for the recorder and the bag
       analysis, have no rosdep key: pip (README, "On a ROS 2 Jazzy install") -->
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-flake8</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
