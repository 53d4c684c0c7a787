<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>bridge_sim</name>
  <version>0.1.0</version>
  <description>
    Real-time simulation of a suspension bridge galloping in a steady crosswind
    (Di Nino and Luongo, Appl. Sci. 2020, 10, 1689): finite-difference model,
    multiple-scale bifurcation analysis, ROS 2 node, MCAP recording and Rerun view.
  </description>
  <!-- example.org is reserved for documentation (RFC 2606): a valid address that
       reaches nobody; the format-3 schema requires a dotted domain -->
  <maintainer email="bridge-sim@example.org">bridge_sim developers</maintainer>
  <license>Apache-2.0</license>

  <!-- ROS interfaces the node and the tools use -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>

  <!-- Python libraries: rosdep keys of rosdistro's rosdep/python.yaml and base.yaml
       (tests/data/rosdep_keys_jazzy.txt). mcap, rerun-sdk, dask[distributed], pyarrow,
       foxglove-sdk, zstandard and lz4 have no rosdep key: install them with pip from
       requirements.lock (./run.sh does; see docs/ros-conventions.md) -->
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-numba</exec_depend>
  <exec_depend>python3-rosbags-pip</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-catkin-pkg</test_depend>
  <test_depend>python3-lxml</test_depend>
  <test_depend>mcap-ros2-support</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
