"""The live view: the running walker served to Foxglove over WebSocket (``bslip live``,
``bslip-bringup --live``; docs/simulator.md "Live view"). :mod:`bslip_ros.live.view` is
ROS-free; the ROS adapter is :mod:`bslip_ros.nodes.live`."""
