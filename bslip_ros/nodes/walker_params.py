"""The shared walker parameters of every bslip node, on an rclpy node.

The parameters themselves (names, units, ranges, defaults) are declared once in
:mod:`bslip_ros.parameters.walker` and declared on a node with the rest of its parameters by
:func:`bslip_ros.nodes.parameters.declare_node_parameters`. This module reads them back:
:func:`walker_values`, :func:`walker_from_parameters`, :func:`policy_from_parameters`.
"""

from __future__ import annotations

from rclpy.node import Node

from bslip_ros.model import Policy, WalkerParams
from bslip_ros.nodes.parameters import Value, current
from bslip_ros.parameters.walker import (
    WALKER_PARAMS,
    check_walker_values,
    policy_from_values,
    walker_from_values,
)

__all__ = ["WALKER_PARAMS", "check_walker_values", "policy_from_parameters",
           "policy_from_values", "walker_from_parameters", "walker_from_values",
           "walker_values"]


def walker_values(node: Node) -> dict[str, Value]:
    """The node's current flat walker values (declared by ``declare_node_parameters``)."""
    return current(node, WALKER_PARAMS)


def walker_from_parameters(node: Node) -> WalkerParams:
    """The core's ``WalkerParams`` of the node's current (validated) walker parameters."""
    return walker_from_values(walker_values(node))


def policy_from_parameters(node: Node) -> Policy:
    """The configured core policy (``BO()`` or ``WO(psi0)``) of ``node``."""
    return policy_from_values(walker_values(node))
