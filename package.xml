<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>bslip_ros</name>
  <version>0.1.0</version>
  <description>
    3D bipedal spring-loaded inverted pendulum (Maus and Seyfarth, "Walking in circles: a
    modelling approach", J. R. Soc. Interface): periodic gaits, stability, and ROS 2 simulator,
    controller and analyzer nodes with MCAP bag recording.
  </description>
  <maintainer email="team@bslip-ros.invalid">bslip_ros team</maintainer>
  <license>MIT</license>

  <!-- ROS 2 client library and the standard message / service packages the nodes use. -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <!-- The RMW the PyPI wheels ship; on a full ROS 2 install any RMW works. -->
  <exec_depend>rmw_fastrtps_cpp</exec_depend>

  <!-- Scientific Python (rosdep keys in rosdistro's python.yaml). -->
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>

  <!-- numba: the stride map's compiler (Debian/Ubuntu package python3-numba).
       rosbags writes rosbag2 MCAP directories (rosbag2 itself is not used: it has no PyPI
       wheels); it is not packaged by Debian/Ubuntu, hence rosdep's pip key.
       gymnasium: bslip_ros.envs (the Gymnasium environment), rosdep's pip key.
       The package reads MCAP with its own reader (bslip_ros.bags.integrity); only the tests
       read bags back with mcap / mcap-ros2-support (test_depend below, the key without a
       python3- prefix; pip). Optional, without rosdep keys, from requirements.txt:
       dask.distributed (the sweeps' Dask scheduler option) and foxglove-sdk (`bslip live`;
       it says how to install it when absent).
       Every key here resolves in rosdistro's rosdep/*.yaml (test/test_workspace.py). -->
  <exec_depend>python3-numba</exec_depend>
  <exec_depend>python3-rosbags-pip</exec_depend>
  <exec_depend>python3-gymnasium-pip</exec_depend>

  <!-- launch/*.launch.xml (`ros2 launch bslip_ros walker.launch.xml`): the XML front end and
       the Node action. Not needed by the executables themselves. -->
  <exec_depend>ros2launch</exec_depend>
  <exec_depend>launch_xml</exec_depend>
  <exec_depend>launch_ros</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-pytest-timeout</test_depend>
  <test_depend>mcap-ros2-support</test_depend>
  <!-- test/test_live.py: a Foxglove WebSocket client decoding the live view -->
  <test_depend>python3-websockets</test_depend>
  <test_depend>python3-protobuf</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
