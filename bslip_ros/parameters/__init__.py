"""The parameter spec of bslip_ros: every walker and node parameter, declared once (ROS-free).

- :mod:`bslip_ros.parameters.params`: :class:`Param` (name, type, unit, range, default,
  description);
- :mod:`bslip_ros.parameters.walker`: the walker parameters and flat values -> ``WalkerParams``;
- :mod:`bslip_ros.parameters.nodes`: the parameters of each node and executable;
- :mod:`bslip_ros.parameters.ros_args`: the start-up check of ``--ros-args`` (unknown names,
  files);
- :mod:`bslip_ros.parameters.help`: ``--help`` of the executables;
  ``python -m bslip_ros.parameters.docs`` writes ``docs/parameters.md``;
- :mod:`bslip_ros.parameters.cli`: the ``bslip`` walker options.
"""

from bslip_ros.parameters.params import NodeParameterError, Param, Value

__all__ = ["NodeParameterError", "Param", "Value"]
