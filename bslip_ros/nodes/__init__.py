"""ROS 2 nodes of bslip_ros: one ``Node`` subclass per module, each with a module-level ``main()``.

The nodes are thin layers over :mod:`bslip_ros.model`; every executable is a console script
(see setup.py) that accepts ``--ros-args --params-file FILE -p name:=value``.
"""
