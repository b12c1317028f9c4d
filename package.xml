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
  <exec_depend>ament_index_python</exec_depend>
  <!-- std_msgs: the message types of bags recorded in the previous format. -->
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>lifecycle_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <!-- A pip key of rosdep; pip brings its dependency mcap with it. -->
  <exec_depend>mcap-ros2-support</exec_depend>
  <!-- No rosdep key exists for osqp (the QP solver) nor for pvlib (weather files): install
       them with pip at the versions pinned in requirements.txt (docs/ros2_from_pip.md). -->
  <!-- Nor for foxglove-sdk (the Foxglove WebSocket server of `deepc-ros live`): pip, at the
       version pinned in requirements.txt (docs/ros2_from_pip.md). -->
  <!-- Nor, at these pins, for dask, distributed, tqdm and threadpoolctl (the studies' runner:
       executors, progress bar, one BLAS thread per worker): pip, at the versions pinned in
       requirements.txt (docs/cluster.md). -->

  <test_depend>ament_flake8</test_depend>
  <test_depend>ament_pep257</test_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
