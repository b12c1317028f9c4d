<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>deepc_ros</name>
  <version>0.1.0</version>
  <description>Data-driven predictive control of buildings: ARX-MPC and OP/BL/IV DeePC on OSQP, with ROS 2 plant, controller and recorder nodes.</description>
  <maintainer email="deepc-ros@example.org">deepc_ros developers</maintainer>
  <license>BSD-3-Clause</license>

  <!-- The messages (a package of its own in deepc_ros_interfaces/): colcon builds it first. -->
  <depend>deepc_ros_interfaces</depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
