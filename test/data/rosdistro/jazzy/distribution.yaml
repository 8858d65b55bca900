# Reduced copy of jazzy/distribution.yaml of the rosdistro snapshot (see README.md here)
release_platforms:
  debian:
  - bookworm
  rhel:
  - '9'
  ubuntu:
  - noble
repositories:
  common_interfaces:
    doc:
      type: git
      url: https://github.com/ros2/common_interfaces.git
      version: jazzy
    release:
      packages:
      - actionlib_msgs
      - common_interfaces
      - diagnostic_msgs
      - geometry_msgs
      - nav_msgs
      - sensor_msgs
      - sensor_msgs_py
      - shape_msgs
      - std_msgs
      - std_srvs
      - stereo_msgs
      - trajectory_msgs
      - visualization_msgs
      tags:
        release: release/jazzy/{package}/{version}
      url: https://github.com/ros2-gbp/common_interfaces-release.git
      version: 5.3.8-1
    source:
      test_pull_requests: true
      type: git
      url: https://github.com/ros2/common_interfaces.git
      version: jazzy
    status: maintained
  launch:
    doc:
      type: git
      url: https://github.com/ros2/launch.git
      version: jazzy
    release:
      packages:
      - launch
      - launch_pytest
      - launch_testing
      - launch_testing_ament_cmake
      - launch_xml
      - launch_yaml
      tags:
        release: release/jazzy/{package}/{version}
      url: https://github.com/ros2-gbp/launch-release.git
      version: 3.4.11-1
    source:
      test_pull_requests: true
      type: git
      url: https://github.com/ros2/launch.git
      version: jazzy
    status: developed
  launch_ros:
    doc:
      type: git
      url: https://github.com/ros2/launch_ros.git
      version: jazzy
    release:
      packages:
      - launch_ros
      - launch_testing_ros
      - ros2launch
      tags:
        release: release/jazzy/{package}/{version}
      url: https://github.com/ros2-gbp/launch_ros-release.git
      version: 0.26.12-1
    source:
      test_pull_requests: true
      type: git
      url: https://github.com/ros2/launch_ros.git
      version: jazzy
    status: maintained
  rcl_interfaces:
    doc:
      type: git
      url: https://github.com/ros2/rcl_interfaces.git
      version: jazzy
    release:
      packages:
      - action_msgs
      - builtin_interfaces
      - composition_interfaces
      - lifecycle_msgs
      - rcl_interfaces
      - rosgraph_msgs
      - service_msgs
      - statistics_msgs
      - test_msgs
      - type_description_interfaces
      tags:
        release: release/jazzy/{package}/{version}
      url: https://github.com/ros2-gbp/rcl_interfaces-release.git
      version: 2.0.4-1
    source:
      test_pull_requests: true
      type: git
      url: https://github.com/ros2/rcl_interfaces.git
      version: jazzy
    status: maintained
  rclpy:
    doc:
      type: git
      url: https://github.com/ros2/rclpy.git
      version: jazzy
    release:
      tags:
        release: release/jazzy/{package}/{version}
      url: https://github.com/ros2-gbp/rclpy-release.git
      version: 7.1.11-1
    source:
      test_pull_requests: true
      type: git
      url: https://github.com/ros2/rclpy.git
      version: jazzy
    status: maintained
  rmw_fastrtps:
    doc:
      type: git
      url: https://github.com/ros2/rmw_fastrtps.git
      version: jazzy
    release:
      packages:
      - rmw_fastrtps_cpp
      - rmw_fastrtps_dynamic_cpp
      - rmw_fastrtps_shared_cpp
      tags:
        release: release/jazzy/{package}/{version}
      url: https://github.com/ros2-gbp/rmw_fastrtps-release.git
      version: 8.4.4-1
    source:
      test_pull_requests: true
      type: git
      url: https://github.com/ros2/rmw_fastrtps.git
      version: jazzy
    status: developed
type: distribution
version: 2
