"""bslip_ros: the 3D bipedal spring-loaded inverted pendulum (Maus & Seyfarth) for ROS 2.

The numerical core lives in :mod:`bslip_ros.model` and never imports rclpy; the ROS 2 nodes
in :mod:`bslip_ros.nodes` and the command line in :mod:`bslip_ros.cli` are thin layers over it.
"""

__version__ = "0.1.0"
